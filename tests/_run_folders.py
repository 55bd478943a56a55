"""Small synthetic results folders (bench and clear) for the report tests: real rows in
the attempt schema and real markers, written by the project's own writers."""

import json
from pathlib import Path

import numpy as np

from binpick.experiments import dataset
from binpick.experiments.runner import RunSettings, prepare_folder
from binpick.loader import load_scenario, replace_path, to_dict


def _cloud(rng, n=300):
    """Points of a 4 cm box face between the pads, in G, with normals along x_G."""
    p = np.c_[rng.uniform(-0.02, 0.02, n), rng.uniform(0.1, 0.115, n), rng.uniform(-0.01, 0.01, n)]
    nrm = np.tile([1.0, 0.0, 0.0], (n, 1))
    return np.c_[p, nrm]


def write_run(folder: Path, kind: str, outcomes: list[list[str]], seed: int = 0) -> Path:
    """A finished run of len(outcomes) rounds; round r has the attempts outcomes[r]."""
    folder = Path(folder)
    rng = np.random.default_rng(seed)
    scenario = load_scenario("station" if kind == "clear" else "clutter_bench")
    scenario = replace_path(scenario, "scene.objects.count", 4).validate()
    sampler = "station" if kind == "clear" else "antipodal"
    prepare_folder(folder, RunSettings(to_dict(scenario), len(outcomes), sampler), False)
    for r, round_outcomes in enumerate(outcomes):
        for a, outcome in enumerate(round_outcomes):
            X = np.eye(4)
            X[:3, 3] = rng.uniform(-0.1, 0.1, 3)
            dataset.write_attempt(folder, dataset.attempt_row(
                scene_seed=100 + r, round=r, attempt=a, sampler=sampler if outcome != "push"
                else "push", objects_before=4 - a // 2, X_WG=X, cost=-50.0 + a,
                cost_terms={"antipodal": -40.0, "vertical": -10.0, "demoted": 0.0},
                outcome=outcome, reason=f"scripted {outcome}",
                target=["004_sugar_box", "box", "sphere"][a % 3], target_size=0.05,
                X_OG=np.eye(4), lifted=[0] if outcome == "success" else [],
                lifted_names=["box"] if outcome == "success" else [], finger_width=0.04,
                perceive_wall_s=0.1 + 0.01 * a, select_wall_s=0.05, execute_wall_s=0.5,
                sim_time_s=7.0, cloud_G=_cloud(rng)))
        picks = [o for o in round_outcomes if o != "push"]
        wins = picks.count("success")
        if kind == "clear":
            marker = {"round": r, "attempts": len(picks), "successes": wins, "moved": wins,
                      "pushes": len(round_outcomes) - len(picks), "drops": picks.count("slip"),
                      "double_picks": 0, "lost": 0, "sim_time_s": 60.0, "sim_wall_s": 120.0,
                      "plan_wall_s": [0.2] * len(picks),
                      "directions": [{"source": 0, "t_start": 0.0, "t_end": 50.0,
                                      "attempts": len(picks), "emptied": wins >= 4}],
                      "by_object": {"box": {"success": wins}}, "stop": "time"}
        else:
            marker = {"round": r, "scene_status": "ok", "objects": 4, "removed": wins,
                      "objects_lost_at_drop": 0, "attempts": len(picks), "successes": wins,
                      "stop": "empty" if wins >= 4 else "no_grasp", "pushes_then_grasp": 0}
        dataset.write_round_marker(folder, r, marker)
    (folder / "summary.json").write_text(json.dumps(
        {"code": {"binpick": "0.1.0", "commit": "a" * 40, "dirty": False}}))
    return folder
