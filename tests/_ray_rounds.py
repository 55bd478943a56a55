"""Round functions for the Ray tests (module level: Ray pickles them by reference)."""

from pathlib import Path

from binpick.errors import ModelError
from binpick.experiments import dataset


def tiny_round(scenario: dict, round_index: int, out: Path) -> dict:
    """Writes two attempt parts and the marker, like a real round, in no time."""
    for a in range(2):
        dataset.write_attempt(out, dataset.attempt_row(
            scene_seed=round_index, round=round_index, attempt=a, sampler="antipodal",
            objects_before=2 - a, X_WG=[[1.0 if i == j else 0.0 for j in range(4)]
                                        for i in range(4)],
            cost=-1.0, cost_terms={}, outcome="success", reason="scripted", target="box",
            target_size=0.05, X_OG=[[0.0] * 4] * 4, lifted=[a], lifted_names=["box"],
            finger_width=0.04, perceive_wall_s=0.0, select_wall_s=0.0, execute_wall_s=0.0,
            sim_time_s=1.0, cloud_G=[[0.0] * 6]))
    summary = {"round": round_index, "attempts": 2}
    dataset.write_round_marker(out, round_index, summary)
    return summary


def models_missing_round(scenario: dict, round_index: int, out: Path) -> dict:
    raise ModelError("cannot resolve package://drake_models/x from BINPICK_DRAKE_MODELS='/none'")
