"""Round functions for the runner's tests: module-level, so worker processes can load them.

A fake round writes ``scenario["parts"]`` attempt parts and its marker, after
``scenario["sleep"]`` seconds; round ``scenario["fail_round"]`` raises instead.
"""

import time

import numpy as np

from binpick.experiments import dataset


def row(round_index: int, attempt: int) -> dict:
    return dataset.attempt_row(
        scene_seed=round_index, round=round_index, attempt=attempt, sampler="antipodal",
        objects_before=1, X_WG=np.eye(4), cost=-1.0, cost_terms={}, outcome="success",
        reason="", target="box", target_size=0.05, X_OG=np.eye(4), lifted=(0,),
        lifted_names=("box",), finger_width=0.02, perceive_wall_s=0.0, select_wall_s=0.0,
        execute_wall_s=0.0, sim_time_s=1.0, cloud_G=np.zeros((0, 6)))


def fake_round(scenario: dict, round_index: int, out) -> dict:
    if round_index == scenario.get("fail_round"):
        raise ValueError(f"round {round_index} failed on purpose")
    time.sleep(scenario.get("sleep", 0.0))
    for a in range(scenario.get("parts", 2)):
        dataset.write_attempt(out, row(round_index, a))
    summary = {"round": round_index, "attempts": scenario.get("parts", 2), "successes": 0}
    dataset.write_round_marker(out, round_index, summary)
    return summary


def pid_job(seconds: float) -> int:
    import os

    time.sleep(seconds)
    return os.getpid()
