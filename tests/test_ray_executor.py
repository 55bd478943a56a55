"""Rounds as Ray tasks: their files come back through Ray, workers get the models, and
errors arrive as one line. The Ray runs are marked slow (they start clusters)."""

import json
import os
from pathlib import Path

import pytest

from _ray_rounds import models_missing_round, tiny_round
from binpick.errors import ModelError, OutputError
from binpick.experiments import dataset
from binpick.experiments.ray_executor import (
    SHIPPED_VAR,
    RayOptions,
    run_remote,
    runtime_env,
    write_round_files,
)


def test_a_task_returns_its_round_files_and_the_driver_writes_them(tmp_path):
    result = run_remote(tiny_round, {}, 3)
    assert result["summary"] == {"round": 3, "attempts": 2}
    assert sorted(result["files"]) == ["attempts/r00003_a000.parquet",
                                       "attempts/r00003_a001.parquet", "rounds/r00003.json"]
    write_round_files(tmp_path, result["files"])
    assert dataset.finished_rounds(tmp_path)[3]["attempts"] == 2
    dataset.check_results(tmp_path)  # the marker's part count matches the parts written
    assert len(dataset.consolidate(tmp_path)) == 2


def test_a_binpick_error_in_a_task_comes_back_as_its_one_line():
    result = run_remote(models_missing_round, {}, 0)
    assert result == {"error": "cannot resolve package://drake_models/x from "
                               "BINPICK_DRAKE_MODELS='/none'", "kind": "ModelError"}


def test_workers_get_the_models_variable_and_their_thread_share(monkeypatch, tmp_path):
    models = os.environ.get("BINPICK_DRAKE_MODELS")
    if models:  # shipped: the folder travels as the task's working directory
        shipped = runtime_env(RayOptions(ship_models=True))
        assert shipped["working_dir"] == str(Path(models))
        assert shipped["env_vars"][SHIPPED_VAR] == "1"
    monkeypatch.setenv("BINPICK_DRAKE_MODELS", "/somewhere/models")
    env = runtime_env(RayOptions(cpus_per_task=2))["env_vars"]
    assert env["BINPICK_DRAKE_MODELS"] == "/somewhere/models"
    assert env["OMP_NUM_THREADS"] == env["OPENBLAS_NUM_THREADS"] == "2"
    monkeypatch.delenv("BINPICK_DRAKE_MODELS")
    with pytest.raises(ModelError, match="--ray-ship-models needs BINPICK_DRAKE_MODELS"):
        runtime_env(RayOptions(ship_models=True))


def _settings(rounds):
    from binpick.experiments.runner import RunSettings

    return RunSettings({"name": "tiny"}, rounds, "antipodal")


@pytest.mark.slow
def test_ray_rounds_land_only_in_out_and_resume_with_the_local_pool(tmp_path, monkeypatch):
    pytest.importorskip("ray")
    import ray

    from binpick.experiments.runner import run_rounds

    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    import _ray_rounds

    # The workers import the test's round functions from a shipped copy of their module.
    ray.init(num_cpus=2, log_to_driver=False, runtime_env={"py_modules": [_ray_rounds]})
    try:
        out = Path("relative/out")
        run_rounds(_settings(3), out, tiny_round, workers=2, executor="ray")
        assert sorted(dataset.finished_rounds(out)) == [0, 1, 2]
        (out / dataset.ROUNDS_DIR / "r00002.json").unlink()  # a round lost to a kill
        with pytest.raises(OutputError):
            run_rounds(_settings(3), out, tiny_round, workers=1)  # not a resume
        run_rounds(_settings(3), out, tiny_round, workers=1, resume=True)  # local resume
        assert len(dataset.consolidate(out)) == 6
        files = [p for p in elsewhere.rglob("*.parquet") if "relative/out" not in str(p)]
        assert files == []
        with pytest.raises(ModelError, match="cannot resolve package://drake_models/x"):
            run_rounds(_settings(2), tmp_path / "bad", models_missing_round, workers=2,
                       executor="ray")
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_a_two_node_cluster_gives_the_local_pool_table(tmp_path, monkeypatch):
    pytest.importorskip("ray")
    monkeypatch.setenv("RAY_worker_niceness", "0")  # as the README says to start nodes
    import ray
    from ray.cluster_utils import Cluster

    from binpick.experiments.clutter import run_round
    from binpick.experiments.runner import RunSettings, run_rounds
    from binpick.loader import load_scenario, replace_path, to_dict

    scenario = replace_path(load_scenario("clutter_bench"), "scene.objects.count", 2)
    scenario = replace_path(scenario, "grasp.samplers", ("antipodal",)).validate()
    settings = RunSettings(to_dict(scenario), rounds=2, sampler="antipodal")
    run_rounds(settings, tmp_path / "local", run_round, workers=1)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    try:
        ray.init(address=cluster.address, log_to_driver=False)
        run_rounds(settings, tmp_path / "ray", run_round, workers=2, executor="ray")
    finally:
        ray.shutdown()
        cluster.shutdown()
    timing = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]
    local = dataset.consolidate(tmp_path / "local").drop_columns(timing).to_pylist()
    remote = dataset.consolidate(tmp_path / "ray").drop_columns(timing).to_pylist()
    # JSON writes NaN as NaN, so the rows of pushes (NaN costs) compare equal too.
    assert len(local) > 0 and json.dumps(remote) == json.dumps(local)
