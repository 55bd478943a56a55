"""The clutter-removal benchmark: single picks per sampler, determinism, the Parquet
table, resume after an interruption, and bad arguments."""

import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.spatial import cKDTree

from binpick.errors import OutputError, ScenarioError
from binpick.experiments import dataset, metrics
from binpick.experiments.clutter import RoundStop, camera_obstacles, run_round, stop_rule
from binpick.experiments.judge import GraspStatus
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.grasping.grasp_cloud import cloud_G_box, cloud_in_gripper
from binpick.grasping.scoring import plan_grasp
from binpick.grasping.synthetic import demo_pile, sample_shapes_cloud
from binpick.loader import from_dict, load_scenario, replace_path, to_dict
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.spec import BinSpec, Scenario
from binpick.spec.grasp import GraspConfig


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
    lo, hi = cloud_G_box()
    assert np.all((cloud_G[:, :3] >= lo - 1e-6) & (cloud_G[:, :3] <= hi + 1e-6))
    assert set(dict(row["cost_terms"])) >= {"antipodal", "vertical"}
    assert dataset.table_version(again) == dataset.SCHEMA_VERSION
    assert json.loads((out / "run.json").read_text())["schema_version"] == dataset.SCHEMA_VERSION


def test_round_summaries_name_the_rule_and_count_pushes_and_rows_the_target(uninterrupted):
    _, settings, summaries, table = uninterrupted
    rule = stop_rule(from_dict(Scenario, settings.scenario).benchmark)
    for s in summaries:
        assert s["stop_rule"] == rule and "push after 3 failures" in rule
        assert 0 <= s["pushes_then_grasp"] <= s["pushes"]
    rows = table.to_pylist()
    pushes = [r for r in rows if r["outcome"] == dataset.PUSH]
    assert len(pushes) == sum(s["pushes"] for s in summaries)
    picks = [r for r in rows if r["outcome"] != dataset.PUSH]
    assert picks and all(r["target"] == "box" and r["target_size"] > 0 for r in picks)
    for r in picks:  # X_OG is the grasp in the box's frame: the pads are near its centre
        X_OG = np.array(r["X_OG"]).reshape(4, 4)
        assert np.linalg.norm(X_OG[:3, 3] + WSG_50.pad_center_y * X_OG[:3, 1]) < 0.08
    summary = metrics.summarize(table, summaries)
    assert summary["attempts"] == len(picks) and summary["pushes"] == len(pushes)
    assert set(summary["outcomes_by_target"]) == {"box"}
    # Every attempt has the tier of its grasp (a lone box: each passes every check).
    assert summary["outcomes_by_tier"] == metrics.outcomes_by_tier(table)
    assert sum(sum(c.values()) for c in summary["outcomes_by_tier"].values()) == len(picks)
    # What each round left is named, with what of it lay too wide to grasp (small boxes:
    # nothing).
    for s in summaries:
        assert len(s["left"]) == s["objects_left"] and s["left_too_wide"] == []
    assert sum(summary["left"].values()) == sum(s["objects_left"] for s in summaries)
    assert summary["rounds_left_too_wide"] == 0
    assert set(summary["outcomes_by_tier"]) == {"0"}


def test_check_tier_names_the_tier_and_the_check():
    assert metrics.check_tier({"cost_terms": [("demoted", 0.0), ("width", 0.05)]}) == "0"
    assert metrics.check_tier({"cost_terms": {"demoted": 1.0, "demoted_tilted": 1.0}}) \
        == "1 tilted"
    assert metrics.check_tier({"cost_terms": None}) == "(unknown)"


def _in_region(p_G, lo, hi, grow):
    return np.all((p_G >= lo - grow) & (p_G <= hi + grow), axis=1)


def test_stored_rows_hold_every_point_the_planner_scored(uninterrupted):
    # The planner counted n_between points between the pads at the sampled pose; the row
    # stores the centred pose (shifted by `shift` along x), so those points sit in the
    # region shifted by -shift. Every one of them must be in cloud_G.
    _, _, _, table = uninterrupted
    lo, hi = WSG_50.region_G(GraspConfig().opening)
    rows = [r for r in table.to_pylist() if r["outcome"] != dataset.PLANNER_ERROR]
    assert rows
    for row in rows:
        terms = dict(row["cost_terms"])
        p_G = np.array(row["cloud_G"])[:, :3]
        p_G[:, 0] += terms["shift"]  # back to the sampled pose's frame
        # float32 storage: the count is bracketed by a region grown / shrunk by 1 um
        assert _in_region(p_G, lo, hi, -1e-6).sum() <= terms["n_between"]
        assert _in_region(p_G, lo, hi, 1e-6).sum() >= terms["n_between"] > 0


def test_cloud_G_holds_every_point_the_cost_scored_between_the_pads():
    bins = station_bins(BinSpec())
    rng = np.random.default_rng(5)
    cloud = sample_shapes_cloud(demo_pile(bins[0], rng), rng, 3000, floor_z=0.0)
    config = GraspConfig()
    plan = plan_grasp(cloud, config, np.random.default_rng(0), bins=bins)
    assert plan.ok and len(plan.top) > 3
    lo, hi = WSG_50.region_G(config.opening)
    beyond_old_cube = 0  # scored points the earlier 0.1 m cube in G left out
    for k in range(len(plan.top)):
        X_WG = plan.top.X_WG[k]  # the centred pose, as the row stores it
        X_sampled = X_WG.copy()  # the cost finds the points between the pads before centring
        X_sampled[:3, 3] -= plan.top.shift[k] * X_WG[:3, 0]
        scored = _in_region((cloud.xyz - X_sampled[:3, 3]) @ X_sampled[:3, :3], lo, hi, 0.0)
        assert scored.sum() == plan.top.n_between[k]
        stored = cloud_in_gripper(cloud.xyz, cloud.normals, X_WG)
        p_G = (cloud.xyz[scored] - X_WG[:3, 3]) @ X_WG[:3, :3]
        distance, index = cKDTree(stored[:, :3]).query(p_G)
        assert distance.max() < 1e-6  # each scored point is a stored row ...
        n_G = cloud.normals[scored] @ X_WG[:3, :3]
        np.testing.assert_allclose(stored[index, 3:], n_G, atol=1e-6)  # ... with its normal
        beyond_old_cube += int(np.sum(np.abs(p_G).max(axis=1) > 0.1))
    assert beyond_old_cube > 0


def test_cloud_G_box_covers_the_open_gripper_with_its_margin():
    lo, hi = cloud_G_box(margin=0.0)
    centres, half = WSG_50.boxes_G(WSG_50.max_separation)
    np.testing.assert_allclose(lo, (centres - half).min(axis=0))
    np.testing.assert_allclose(hi, (centres + half).max(axis=0))
    region_lo, region_hi = WSG_50.region_G(WSG_50.max_separation)
    assert np.all(lo <= region_lo) and np.all(hi >= region_hi)
    grown_lo, grown_hi = cloud_G_box(margin=0.02)
    np.testing.assert_allclose(grown_hi - hi, 0.02)
    np.testing.assert_allclose(lo - grown_lo, 0.02)


def test_outcome_and_stop_names_are_the_stored_strings():
    assert dataset.OUTCOMES == ("success", "double_pick", "miss", "slip", "collision_abort",
                                "blew_up", "planner_error")
    assert dataset.REMOVED_OUTCOMES == ("success", "double_pick")
    assert [s.value for s in RoundStop] == ["empty", "consecutive_failures", "attempt_limit",
                                            "no_grasp", "scene_blew_up", "blew_up",
                                            "planner_error"]
    assert json.dumps({"stop": RoundStop.EMPTY}) == '{"stop": "empty"}'
    assert set(metrics.summarize(dataset.SCHEMA.empty_table(), [])["outcomes"]) == \
        set(dataset.OUTCOMES)
    assert GraspStatus.SUCCESS in dataset.OUTCOMES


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
    finished_before = dataset.finished_rounds(tmp_path)[0]
    resumed = run_rounds(settings, tmp_path, run_round, workers=1, resume=True)
    assert resumed[0] == finished_before  # the finished round was not redone
    timing = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]
    rows = [dataset.consolidate(tmp_path).drop_columns(timing).to_pylist(),
            table.drop_columns(timing).to_pylist()]
    assert json.dumps(rows[0]) == json.dumps(rows[1])  # NaN (pushes' costs) equal as JSON


def _run_file(settings, version=dataset.SCHEMA_VERSION) -> str:
    return json.dumps({**dataclasses.asdict(settings), "schema_version": version})


def test_corrupt_parquet_on_resume_is_reported_not_overwritten(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    (tmp_path / "run.json").write_text(_run_file(settings))
    part = tmp_path / dataset.ATTEMPTS_DIR / "r00000_a000.parquet"
    part.parent.mkdir()
    part.write_bytes(b"PAR1 this is not a parquet file")
    with pytest.raises(dataset.CorruptResultsError, match="r00000_a000.parquet"):
        run_rounds(settings, tmp_path, run_round, workers=1, resume=True)
    assert part.read_bytes() == b"PAR1 this is not a parquet file"


def test_resume_refuses_another_schema_version(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    # A folder of version 1 (its run.json recorded no version).
    (tmp_path / "run.json").write_text(json.dumps(dataclasses.asdict(settings)))
    with pytest.raises(dataset.SchemaVersionError, match="version 1.*writes version 3"):
        run_rounds(settings, tmp_path, run_round, resume=True)
    # A folder of version 2, written before the target columns and push rows.
    (tmp_path / "run.json").write_text(_run_file(settings, version=2))
    with pytest.raises(dataset.SchemaVersionError, match="version 2.*writes version 3"):
        run_rounds(settings, tmp_path, run_round, resume=True)
    (tmp_path / "run.json").write_text(_run_file(settings, version=4))
    with pytest.raises(dataset.SchemaVersionError, match="version 4.*writes version 3"):
        run_rounds(settings, tmp_path, run_round, resume=True)


def test_a_part_of_another_schema_version_is_refused(tmp_path):
    import pyarrow as pa

    old = pa.schema(list(dataset.SCHEMA))  # the same columns, no version: version 1
    row = dataset.attempt_row(
        scene_seed=1, round=0, attempt=0, sampler="antipodal", objects_before=1,
        X_WG=np.eye(4), cost=-1.0, cost_terms={}, outcome="miss", reason="", target="box",
        target_size=0.05, X_OG=np.eye(4), lifted=(),
        lifted_names=(), finger_width=0.0, perceive_wall_s=0.0, select_wall_s=0.0,
        execute_wall_s=0.0, sim_time_s=0.0, cloud_G=np.zeros((0, 6)))
    path = tmp_path / dataset.ATTEMPTS_DIR / "r00000_a000.parquet"
    path.parent.mkdir()
    pq.write_table(pa.Table.from_pylist([row], schema=old), path)
    with pytest.raises(dataset.SchemaVersionError, match="r00000_a000.parquet.*version 1"):
        dataset.consolidate(tmp_path)
    dataset.write_attempt(tmp_path, row)  # the same part in this version reads back
    assert dataset.table_version(dataset.consolidate(tmp_path)) == dataset.SCHEMA_VERSION


def test_resume_refuses_another_code_version(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all", code_version="abc")
    (tmp_path / "run.json").write_text(_run_file(settings))
    with pytest.raises(OutputError, match="'abc'.*'def'"):
        run_rounds(dataclasses.replace(settings, code_version="def"), tmp_path, run_round,
                   resume=True)


def test_attempt_row_names_the_bad_columns():
    with pytest.raises(ScenarioError, match="missing columns.*'cloud_G'.*unknown.*'colour'"):
        dataset.attempt_row(colour=1)


def test_existing_results_need_resume(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    (tmp_path / "run.json").write_text(json.dumps({"schema_version": dataset.SCHEMA_VERSION}))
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
    assert "from 1 to" in capsys.readouterr().err


@pytest.mark.slow
def test_ray_executor_gives_the_local_table(uninterrupted, tmp_path):
    pytest.importorskip("ray")
    _, settings, _, table = uninterrupted
    run_rounds(settings, tmp_path, run_round, workers=2, executor="ray")
    timing = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]
    rows = [dataset.consolidate(tmp_path).drop_columns(timing).to_pylist(),
            table.drop_columns(timing).to_pylist()]
    assert json.dumps(rows[0]) == json.dumps(rows[1])  # NaN (pushes' costs) equal as JSON


def test_unknown_executor_is_refused(tmp_path):
    settings = RunSettings(to_dict(_scenario()), rounds=1, sampler="all")
    with pytest.raises(ScenarioError, match="executor='dask'"):
        run_rounds(settings, tmp_path, run_round, executor="dask")
