"""Range checks shared by the spec modules: each raises ScenarioError naming the field."""

from __future__ import annotations

import math

from binpick.errors import ScenarioError


def finite(value, path: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{path}={value!r}; expected a finite number")


def positive(value, path: str) -> None:
    finite(value, path)
    if value <= 0:
        raise ScenarioError(f"{path}={value}; expected a finite value > 0")


def nonneg(value, path: str) -> None:
    finite(value, path)
    if value < 0:
        raise ScenarioError(f"{path}={value}; expected a finite value >= 0")


def int_at_least(value, low: int, path: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ScenarioError(f"{path}={value!r}; expected an integer >= {low}")
