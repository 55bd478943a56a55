"""The schema of a simulator-tuning task (``scenarios/tune/*.yaml``).

A task is a small scene of primitives on fixed boxes, simulated for
``duration`` seconds, with a target final state and a tolerance, and the
physics parameters a search may change. SI units; angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from binpick.errors import ScenarioError
from binpick.spec.checks import finite, int_at_least, positive
from binpick.spec.physics import PhysicsSpec

# Parameters a search may change: PhysicsSpec fields, and "friction" for both coefficients.
CONTINUOUS = ("friction", "static_friction", "dynamic_friction", "hunt_crossley_dissipation",
              "hydroelastic_modulus", "point_stiffness", "relaxation_time", "time_step",
              "angular_damping")
CATEGORICAL = {"contact_model": ("hydroelastic", "point", "hydroelastic_with_fallback"),
               "discrete_contact_approximation": ("sap", "lagged", "similar", "tamsi")}
MAX_GRID = 100_000  # evaluations a grid may ask for


def _triple(values, path: str) -> None:
    for i, v in enumerate(values):
        finite(v, f"{path}[{i}]")


@dataclass(frozen=True)
class Placement:
    """xyz: m, in W; rpy_deg: degrees, roll-pitch-yaw of the body in W."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self, path: str) -> None:
        _triple(self.xyz, f"{path}.xyz")
        _triple(self.rpy_deg, f"{path}.rpy_deg")


@dataclass(frozen=True)
class FixtureSpec:
    """A box welded to the world (a floor, a ramp, a plate); size: m."""

    name: str
    size: tuple[float, float, float]
    pose: Placement = field(default_factory=Placement)

    def validate(self, path: str) -> None:
        for i, v in enumerate(self.size):
            positive(v, f"{path}.size[{i}]")
        self.pose.validate(f"{path}.pose")


@dataclass(frozen=True)
class BodySpec:
    """A free primitive: kind (box, sphere, cylinder, ...), its size (m, as the object
    library's shapes take it), mass (kg), and where it starts (at rest)."""

    name: str
    kind: str
    size: tuple[float, ...]
    mass: float
    pose: Placement = field(default_factory=Placement)

    def validate(self, path: str) -> None:
        for i, v in enumerate(self.size):
            positive(v, f"{path}.size[{i}]")
        positive(self.mass, f"{path}.mass")
        self.pose.validate(f"{path}.pose")


@dataclass(frozen=True)
class TargetSpec:
    """What the final state must be.

    kind "region": body ``body``'s final origin, in fixture ``frame``'s frame (or
    "world"), lies within [low, high] on every axis; the error is the distance (m)
    from the region. kind "still": no body moves more than ``tolerance`` (m) from
    its start at any time; the error is the largest displacement beyond it.
    """

    kind: Literal["region", "still"]
    body: str = ""
    frame: str = "world"
    low: tuple[float, float, float] = (-math.inf,) * 3
    high: tuple[float, float, float] = (math.inf,) * 3
    tolerance: float = 0.005

    def validate(self, path: str, bodies: set[str], fixtures: set[str]) -> None:
        if self.kind == "region":
            if self.body not in bodies:
                raise ScenarioError(f"{path}.body={self.body!r}; expected one of the task's "
                                    f"bodies: {', '.join(sorted(bodies)) or 'none'}")
            if self.frame != "world" and self.frame not in fixtures:
                raise ScenarioError(f"{path}.frame={self.frame!r}; expected 'world' or a "
                                    f"fixture: {', '.join(sorted(fixtures)) or 'none'}")
            for i, (lo, hi) in enumerate(zip(self.low, self.high)):
                if math.isnan(lo) or math.isnan(hi) or lo > hi:
                    raise ScenarioError(f"{path}: low[{i}]={lo} > high[{i}]={hi}; expected "
                                        "low <= high on every axis")
        positive(self.tolerance, f"{path}.tolerance")


@dataclass(frozen=True)
class ParameterRange:
    """One searched parameter: a continuous range [low, high] (``log``: spaced by
    ratio), or the ``values`` of a categorical one (contact_model, ...)."""

    name: str
    low: float = math.nan
    high: float = math.nan
    log: bool = False
    values: tuple[str, ...] = ()

    @property
    def categorical(self) -> bool:
        return self.name in CATEGORICAL

    def validate(self, path: str) -> None:
        if self.categorical:
            allowed = CATEGORICAL[self.name]
            if not self.values or any(v not in allowed for v in self.values):
                raise ScenarioError(f"{path}.values={list(self.values)}; expected some of "
                                    f"{', '.join(allowed)}")
            return
        if self.name not in CONTINUOUS:
            raise ScenarioError(f"{path}.name={self.name!r}; expected one of "
                                f"{', '.join(CONTINUOUS + tuple(CATEGORICAL))}")
        finite(self.low, f"{path}.low")
        finite(self.high, f"{path}.high")
        if self.low > self.high:
            raise ScenarioError(f"{path}: low={self.low} > high={self.high}; expected "
                                "low <= high")
        if self.log and self.low <= 0:
            raise ScenarioError(f"{path}.low={self.low}; a log range needs low > 0")
        if self.name == "time_step" and self.low <= 0:
            raise ScenarioError(f"{path}.low={self.low}; expected a time step > 0 s")


@dataclass(frozen=True)
class TuneTask:
    """A tuning task. physics: the starting parameters (the scenario's own by default);
    known_good: parameters that meet the target (checked by the tests); grid: points per
    continuous parameter of a grid search; check_period: s, between blow-up checks."""

    name: str
    description: str = ""
    duration: float = 2.0
    fixtures: tuple[FixtureSpec, ...] = ()
    bodies: tuple[BodySpec, ...] = ()
    target: TargetSpec = field(default_factory=lambda: TargetSpec("still"))
    parameters: tuple[ParameterRange, ...] = ()
    physics: PhysicsSpec = field(default_factory=PhysicsSpec)
    known_good: dict[str, float | str] = field(default_factory=dict)
    grid: int = 5
    check_period: float = 0.05

    def validate(self) -> TuneTask:
        positive(self.duration, "duration")
        positive(self.check_period, "check_period")
        int_at_least(self.grid, 2, "grid", high=1000)
        if not self.bodies:
            raise ScenarioError("bodies: a tuning task needs at least one free body")
        names = [b.name for b in self.bodies] + [f.name for f in self.fixtures]
        if len(set(names)) != len(names):
            raise ScenarioError(f"bodies and fixtures: names must be unique, got {names}")
        for i, f in enumerate(self.fixtures):
            f.validate(f"fixtures[{i}]")
        for i, b in enumerate(self.bodies):
            b.validate(f"bodies[{i}]")
        self.target.validate("target", {b.name for b in self.bodies},
                             {f.name for f in self.fixtures})
        seen = set()
        for i, p in enumerate(self.parameters):
            p.validate(f"parameters[{i}]")
            if p.name in seen:
                raise ScenarioError(f"parameters[{i}].name={p.name!r} appears twice")
            seen.add(p.name)
        if not self.parameters:
            raise ScenarioError("parameters: a tuning task needs at least one parameter to search")
        points = math.prod(len(p.values) if p.categorical else self.grid
                           for p in self.parameters)
        if points > MAX_GRID:
            raise ScenarioError(f"grid: {points} evaluations; expected at most {MAX_GRID} "
                                "(fewer points or parameters, or --method random)")
        allowed = set(CONTINUOUS) | set(CATEGORICAL)
        for k in self.known_good:
            if k not in allowed:
                raise ScenarioError(f"known_good.{k}: unknown parameter; expected one of "
                                    f"{', '.join(sorted(allowed))}")
        self.physics.validate("physics")
        return self
