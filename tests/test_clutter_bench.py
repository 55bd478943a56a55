"""The clutter-removal benchmark: single picks per sampler, determinism, the Parquet
table, resume after an interruption, and bad arguments."""

import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from binpick.errors import OutputError, ScenarioError
from binpick.experiments import dataset
from binpick.experiments.clutter import camera_obstacles, run_round
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.loader import load_scenario, replace_path, to_dict


def _scenario(count=2, object_set="box", seed=11):
    s = load_scenario("clutter_bench")
    s = replace_path(s, "scene.objects.count", count)
    s = replace_path(s, "scene.objects.set", object_set)
    return dataclasses.replace(s, seed=seed).validate()


@pytest.mark.parametrize("sampler", ["antipodal", "raycast", "curvature"])
def test_single_box_alone_is_picked_by_each_sampler(sampler):
    from binpick.experiments.grasp_trial import run_grasp_trial
    from binpick.grasping.scoring import plan_grasp
    from binpick.models.bins import station_bins
    from binpick.models.objects import make_object
    from binpick.perception.pipeline import perceive
    from binpick.scene.state import QualityReport, SceneState

    scenario = replace_path(_scenario(count=1, object_set="foam_brick"), "grasp.samplers",
                            (sampler,))
    # The brick lies flat in the middle of bin 0, turned 30 degrees: every camera sees it.
    bin0 = station_bins(scenario.scene.bin)[0]
    X_BO = np.eye(4)
    X_BO[:3, :3] = np.array([[np.cos(0.5), -np.sin(0.5), 0], [np.sin(0.5), np.cos(0.5), 0],
                             [0, 0, 1]])
    X_BO[:3, 3] = (0.03, -0.02, 0.025)
    brick = make_object("foam_brick", None)
    state = SceneState(scenario, [brick], (bin0.X_WB.GetAsMatrix4() @ X_BO)[None],
                       QualityReport(True, True, 0.0))
    cloud = perceive(state, scenario=scenario).cloud
    plan = plan_grasp(cloud, scenario.grasp, np.random.default_rng(0),
                      bins=station_bins(scenario.scene.bin), obstacles=camera_obstacles(scenario))
    assert plan.ok, plan.status
    outcome = run_grasp_trial(state, plan.best_X_WG, scenario=scenario)
    assert outcome.status == "success", outcome.reason
    assert outcome.lifted == (0,)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    settings = RunSettings(to_dict(_scenario()), rounds=2, sampler="all")
    summaries = run_rounds(settings, out, run_round, workers=1)
    return out, settings, summaries, dataset.consolidate(out)


def test_rows_have_the_documented_schema_and_round_trip(uninterrupted):
    out, _, summaries, table = uninterrupted
    assert table.schema.equals(dataset.SCHEMA)
    assert len(table) == sum(s["attempts"] for s in summaries) > 0
    again = pq.read_table(out / dataset.TABLE_NAME)
    assert again.equals(table)
    row = table.to_pylist()[0]
    X_WG = np.array(row["X_WG"]).reshape(4, 4)
    np.testing.assert_allclose(X_WG[:3, :3] @ X_WG[:3, :3].T, np.eye(3), atol=1e-9)
    assert row["outcome"] in ("success", "double_pick", "miss", "slip", "collision_abort",
                              "blew_up")
    cloud_G = np.array(row["cloud_G"])
    assert cloud_G.ndim == 2 and cloud_G.shape[1] == 6 and len(cloud_G) > 0
    assert np.all(np.abs(cloud_G[:, :3]) <= 0.1 + 1e-6)  # points near the gripper, in G
    assert set(dict(row["cost_terms"])) >= {"antipodal", "vertical"}


def test_a_round_is_deterministic_by_seed(uninterrupted, tmp_path):
    out, settings, summaries, table = uninterrupted
    summary = run_round(settings.scenario, 1, tmp_path)
    assert {k: v for k, v in summary.items() if not k.endswith("wall_s")} == \
        {k: v for k, v in summaries[1].items() if not k.endswith("wall_s")}
    redo = dataset.consolidate(tmp_path).drop_columns(
        ["perceive_wall_s", "select_wall_s", "execute_wall_s"])
    first = table.filter(pq.read_table(out / dataset.TABLE_NAME)["round"].to_numpy() == 1)
    assert redo.equals(first.drop_columns(["perceive_wall_s", "select_wall_s",
                                           "execute_wall_s"]))


def test_resume_after_interruption_gives_the_same_table(uninterrupted, tmp_path):
    out, settings, _, table = uninterrupted
    # A run killed during round 1: round 0 finished, round 1 left one attempt part.
    run_rounds(dataclasses.replace(settings), tmp_path, run_round, workers=1)
    (tmp_path / dataset.ROUNDS_DIR / "r00001.json").unlink()
    parts_round1 = [p for p in dataset.attempt_parts(tmp_path) if p.name.startswith("r00001")]
    for p in parts_round1[1:]:
        p.unlink()
    finished_before = json.loads((tmp_path / dataset.ROUNDS_DIR / "r00000.json").read_text())
    resumed = run_rounds(settings, tmp_path, run_round, workers=1, resume=True)
    assert resumed[0] == finished_before  # the finished round was not redone
    timing = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]
    assert dataset.consolidate(tmp_path).drop_columns(timing).equals(table.drop_columns(timing))


def test_corrupt_parquet_on_resume_is_reported_not_overwritten(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    (tmp_path / "run.json").write_text(json.dumps(dataclasses.asdict(settings)))
    part = tmp_path / dataset.ATTEMPTS_DIR / "r00000_a000.parquet"
    part.parent.mkdir()
    part.write_bytes(b"PAR1 this is not a parquet file")
    with pytest.raises(dataset.CorruptResultsError, match="r00000_a000.parquet"):
        run_rounds(settings, tmp_path, run_round, workers=1, resume=True)
    assert part.read_bytes() == b"PAR1 this is not a parquet file"


def test_existing_results_need_resume(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    (tmp_path / "run.json").write_text("{}")
    with pytest.raises(OutputError, match="--resume"):
        run_rounds(settings, tmp_path, run_round)
    with pytest.raises(OutputError, match="different settings"):
        run_rounds(settings, tmp_path, run_round, resume=True)


@pytest.mark.parametrize("rounds, workers, match", [(0, 1, "rounds=0"), (1, 0, "workers=0")])
def test_invalid_counts_are_refused(tmp_path, rounds, workers, match):
    settings = RunSettings(to_dict(_scenario()), rounds=rounds, sampler="all")
    with pytest.raises(ScenarioError, match=match):
        run_rounds(settings, tmp_path, run_round, workers=workers)


def test_unwritable_output_folder_is_refused(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    with pytest.raises(OutputError, match="not writable|cannot"):
        run_rounds(settings, "/proc/binpick-results", run_round)


def test_bench_cli_rejects_bad_arguments(capsys):
    from binpick.cli import main

    with pytest.raises(SystemExit):
        main(["bench", "--rounds", "0"])
    assert "positive" in capsys.readouterr().err


@pytest.mark.slow
def test_ray_executor_gives_the_local_table(uninterrupted, tmp_path):
    pytest.importorskip("ray")
    _, settings, _, table = uninterrupted
    run_rounds(settings, tmp_path, run_round, workers=2, executor="ray")
    timing = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]
    assert dataset.consolidate(tmp_path).drop_columns(timing).equals(table.drop_columns(timing))


def test_unknown_executor_is_refused(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    with pytest.raises(ScenarioError, match="executor='dask'"):
        run_rounds(settings, tmp_path, run_round, executor="dask")
