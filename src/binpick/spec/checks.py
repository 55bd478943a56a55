"""Range checks shared by the spec modules: each raises ScenarioError naming the field."""

from __future__ import annotations

import math
import reprlib

from binpick.errors import ScenarioError


def finite(value, path: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{path}={short(value)}; expected a finite number")


def positive(value, path: str) -> None:
    finite(value, path)
    if value <= 0:
        raise ScenarioError(f"{path}={value}; expected a finite value > 0")


def nonneg(value, path: str) -> None:
    finite(value, path)
    if value < 0:
        raise ScenarioError(f"{path}={value}; expected a finite value >= 0")


# The largest value a size-like integer (a count of samples, points, rotations, rounds)
# may take unless its field says otherwise: far beyond any real use, and refused before
# any work or allocation is sized by it.
MAX_SIZE = 1_000_000


def int_at_least(value, low: int, path: str, high: int = MAX_SIZE) -> None:
    """An integer in [low, high] (refused with the field's path otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ScenarioError(f"{path}={short(value)}; expected an integer from {low} to {high}")


def short(value, limit: int = 60) -> str:
    """``repr(value)`` cut to about ``limit`` characters, in bounded time and memory (user
    data may be huge or, through YAML aliases, exponentially nested)."""
    return _REPR.repr(value)[:limit + 3]


_REPR = reprlib.Repr()  # Python 3.11's Repr takes no limits as arguments
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict, _REPR.maxset = 2, 4, 4, 4, 4
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 40
