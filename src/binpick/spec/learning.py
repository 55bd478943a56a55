"""LabellingSpec: how ``binpick data`` labels grasps in physics (the scenario's ``labelling``).

Like every spec module, it imports only the errors and the shared range checks.
"""

from __future__ import annotations

from dataclasses import dataclass

from binpick.errors import ScenarioError
from binpick.spec.checks import int_at_least


@dataclass(frozen=True)
class LabellingSpec:
    """Which candidates of a pile are tried, and from which pile states.

    A pile is perceived once per stage; that stage's chosen candidates are each run
    in physics from the same state. The best-ranked one that succeeded then takes
    its object out, and the next stage starts from what is left.
    stages: pile states per pile (fewer when a stage has no grasp or no success).
    top: the best-ranked distinct candidates tried per stage.
    spread: distinct candidates at ranks spread evenly over the rest of the feasible ones.
    random: distinct feasible candidates drawn at random from the rest, so the labels
        are not only of the grasps the geometric cost likes.
    freeze_far: weld the objects out of the gripper's reach where they lie (same
        outcomes, about half the wall time, ``grasp_trial.far_objects``).
    """

    stages: int = 4
    top: int = 4
    spread: int = 4
    random: int = 4
    freeze_far: bool = True

    def validate(self, path: str = "labelling") -> LabellingSpec:
        int_at_least(self.stages, 1, f"{path}.stages", 1000)
        for name in ("top", "spread", "random"):
            int_at_least(getattr(self, name), 0, f"{path}.{name}", 10_000)
        if self.top + self.spread + self.random == 0:
            raise ScenarioError(f"{path}: top, spread and random are all 0; expected at least "
                                "one candidate per stage")
        return self

    @property
    def per_stage(self) -> int:
        return self.top + self.spread + self.random
