"""Statistics for reporting: Wilson score intervals and percentiles."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from binpick.errors import ScenarioError

Z95 = 1.959963984540054  # two-sided 95% normal quantile


@dataclass(frozen=True)
class Rate:
    """A success rate: ``successes`` of ``trials`` with its Wilson 95% interval."""

    successes: int
    trials: int
    low: float
    high: float

    @property
    def value(self) -> float:
        return self.successes / self.trials if self.trials else math.nan

    def __str__(self) -> str:
        if not self.trials:
            return "n/a (0 trials)"
        return (f"{100 * self.value:.1f}% [{100 * self.low:.1f}, {100 * self.high:.1f}] "
                f"(n={self.trials})")


def wilson(successes: int, trials: int, z: float = Z95) -> Rate:
    """The Wilson score interval for a binomial proportion (95% by default)."""
    if trials < 0 or not 0 <= successes <= trials:
        raise ScenarioError(f"wilson: successes={successes}, trials={trials}; expected "
                            "0 <= successes <= trials")
    if trials == 0:
        return Rate(0, 0, 0.0, 1.0)
    p = successes / trials
    denom = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return Rate(successes, trials, max(0.0, centre - half), min(1.0, centre + half))


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """(low, high) of the Wilson 95% interval; (0, 1) for no trials."""
    r = wilson(successes, trials)
    return (r.low, r.high)


def by_frequency(names) -> dict[str, int]:
    """Occurrences of each name, most first (then by name)."""
    return dict(sorted(Counter(names).items(), key=lambda kv: (-kv[1], kv[0])))


def percentile(values, q: float) -> float:
    """The q-th percentile (0-100) of ``values``; NaN when empty."""
    values = np.asarray(list(values), dtype=float)
    return float(np.percentile(values, q)) if len(values) else math.nan
