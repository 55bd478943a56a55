"""Which objects are drawn, and how many: shared by the scene (its pile) and the
station (the all-day run's reserve), so that neither area spec imports the other."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from binpick.errors import ScenarioError
from binpick.spec.checks import int_at_least

# Objects in one pile: far beyond what a bin holds (the capacity check says how many fit),
# refused before anything is sized by the count.
MAX_OBJECTS = 1000


@dataclass(frozen=True)
class ObjectSelection:
    """Which objects a scene draws, and how many.

    Exactly one source is used, in this order of precedence: ``mix`` (weights
    by object or set name), then ``names`` (drawn uniformly), then ``set``.
    """

    count: int = 5
    set: str = "all"
    names: tuple[str, ...] = ()
    mix: dict[str, float] = field(default_factory=dict)

    def validate(self, path: str = "scene.objects") -> None:
        int_at_least(self.count, 1, f"{path}.count", MAX_OBJECTS)
        for key, weight in self.mix.items():
            if not (math.isfinite(weight) and weight >= 0):
                raise ScenarioError(f"{path}.mix.{key}={weight}; expected a weight >= 0")
        if self.mix and sum(self.mix.values()) <= 0:
            raise ScenarioError(f"{path}.mix has all-zero weights; expected a positive total")
