"""Typed scenario schemas and their strict YAML loading.

A scenario is a tree of frozen dataclasses. Loading rejects unknown keys,
wrong types and out-of-range values with a ScenarioError that names the
offending field by its dotted path (for example ``scene.objects.count``).
Angles are radians in code; YAML may write ``!Rpy {deg: [r, p, y]}``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from binpick.errors import OutputError, ScenarioError
from binpick.experiments.spec import BenchmarkSpec, ExecutionSpec
from binpick.grasping.spec import GraspConfig
from binpick.perception.spec import PerceptionSpec

ContactModel = Literal["hydroelastic", "point", "hydroelastic_with_fallback"]
ContactApproximation = Literal["sap", "lagged", "similar", "tamsi"]


@dataclass(frozen=True)
class PhysicsSpec:
    """Simulator parameters for every physics run (SI units).

    time_step: s, the discrete MultibodyPlant period.
    contact_model: "hydroelastic_with_fallback" uses hydroelastic where both
        geometries support it and point contact elsewhere.
    discrete_contact_approximation: SAP-family ("sap", "lagged", "similar") or "tamsi".
    static_friction, dynamic_friction: Coulomb coefficients for every geometry.
    hydroelastic_modulus: Pa, for compliant object geometry.
    hunt_crossley_dissipation: s/m, contact damping.
    relaxation_time: s, SAP's linear-dissipation time scale.
    point_stiffness: N/m, the point-contact penalty stiffness.
    angular_damping: N m s, on each object's free (or planar) joint; it stands in
        for rolling resistance so that round objects come to rest.
    mass_scale: multiplies every object's mass and inertia.
    masses: kg, per object name, overriding the library mass.
    """

    time_step: float = 2e-3
    contact_model: ContactModel = "hydroelastic_with_fallback"
    discrete_contact_approximation: ContactApproximation = "sap"
    static_friction: float = 0.9
    dynamic_friction: float = 0.7
    hydroelastic_modulus: float = 5e7
    hunt_crossley_dissipation: float = 5.0
    relaxation_time: float = 0.05
    point_stiffness: float = 2e5
    angular_damping: float = 1e-3
    mass_scale: float = 1.0
    masses: dict[str, float] = field(default_factory=dict)

    def validate(self, path: str = "physics") -> None:
        _positive(self.time_step, f"{path}.time_step")
        _nonneg(self.static_friction, f"{path}.static_friction")
        _nonneg(self.dynamic_friction, f"{path}.dynamic_friction")
        if self.dynamic_friction > self.static_friction:
            raise ScenarioError(
                f"{path}.dynamic_friction={self.dynamic_friction} exceeds "
                f"static_friction={self.static_friction}; expected dynamic <= static"
            )
        _positive(self.hydroelastic_modulus, f"{path}.hydroelastic_modulus")
        _nonneg(self.hunt_crossley_dissipation, f"{path}.hunt_crossley_dissipation")
        _nonneg(self.relaxation_time, f"{path}.relaxation_time")
        _positive(self.point_stiffness, f"{path}.point_stiffness")
        _nonneg(self.angular_damping, f"{path}.angular_damping")
        _positive(self.mass_scale, f"{path}.mass_scale")
        for name, mass in self.masses.items():
            _positive(mass, f"{path}.masses.{name}")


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
        if self.count <= 0:
            raise ScenarioError(f"{path}.count={self.count}; expected a positive object count")
        for key, weight in self.mix.items():
            if not (math.isfinite(weight) and weight >= 0):
                raise ScenarioError(f"{path}.mix.{key}={weight}; expected a weight >= 0")
        if self.mix and sum(self.mix.values()) <= 0:
            raise ScenarioError(f"{path}.mix has all-zero weights; expected a positive total")


@dataclass(frozen=True)
class PrimitiveSizes:
    """Ranges for procedural primitives, metres and kg/m^3.

    Each primitive draws its dimensions uniformly in [min_size, max_size]
    (box edges, diameters, lengths); density sets the mass.
    """

    min_size: float = 0.03
    max_size: float = 0.08
    density: float = 500.0

    def validate(self, path: str = "scene.primitives") -> None:
        _positive(self.min_size, f"{path}.min_size")
        _positive(self.max_size, f"{path}.max_size")
        if self.min_size > self.max_size:
            raise ScenarioError(
                f"{path}.min_size={self.min_size} > max_size={self.max_size}; expected min <= max"
            )
        _positive(self.density, f"{path}.density")


@dataclass(frozen=True)
class BinSpec:
    """The project's bin: a floor plus four walls (metres).

    inner_size: (x, y, z) inside dimensions; z is the wall height above the floor.
    wall_thickness, floor_thickness: m.
    """

    inner_size: tuple[float, float, float] = (0.39, 0.53, 0.195)
    wall_thickness: float = 0.05
    floor_thickness: float = 0.015

    def validate(self, path: str = "scene.bin") -> None:
        if len(self.inner_size) != 3:
            raise ScenarioError(f"{path}.inner_size={self.inner_size}; expected 3 numbers")
        for i, v in enumerate(self.inner_size):
            _positive(v, f"{path}.inner_size[{i}]")
        _positive(self.wall_thickness, f"{path}.wall_thickness")
        _positive(self.floor_thickness, f"{path}.floor_thickness")


@dataclass(frozen=True)
class SettleSpec:
    """When a dropped pile counts as settled.

    Every object's speed (m/s, translational; rad/s times a 0.05 m lever for
    rotation) must stay below ``speed_threshold`` for ``hold_time`` seconds.
    The simulation also stops at ``timeout`` simulated seconds.
    """

    speed_threshold: float = 0.01
    hold_time: float = 0.1
    timeout: float = 4.0
    check_period: float = 0.02

    def validate(self, path: str = "scene.settle") -> None:
        _positive(self.speed_threshold, f"{path}.speed_threshold")
        _nonneg(self.hold_time, f"{path}.hold_time")
        _positive(self.timeout, f"{path}.timeout")
        _positive(self.check_period, f"{path}.check_period")


@dataclass(frozen=True)
class SceneSpec:
    """A random cluttered scene: what is dropped, where, and when it is at rest.

    planar: objects move on PlanarJoints (x, z, theta) in the bin's xz plane.
    bin_index: which of the station's two bins (0 or 1) receives the pile.
    drop_gap: m, vertical clearance between consecutive objects at the start.
    max_penetration: m, the quality report's penetration tolerance.
    """

    objects: ObjectSelection = field(default_factory=ObjectSelection)
    primitives: PrimitiveSizes = field(default_factory=PrimitiveSizes)
    bin: BinSpec = field(default_factory=BinSpec)
    settle: SettleSpec = field(default_factory=SettleSpec)
    planar: bool = False
    bin_index: int = 0
    drop_gap: float = 0.005
    max_penetration: float = 0.002

    def validate(self, path: str = "scene") -> None:
        self.objects.validate(f"{path}.objects")
        self.primitives.validate(f"{path}.primitives")
        self.bin.validate(f"{path}.bin")
        self.settle.validate(f"{path}.settle")
        if self.bin_index not in (0, 1):
            raise ScenarioError(f"{path}.bin_index={self.bin_index}; expected 0 or 1")
        _nonneg(self.drop_gap, f"{path}.drop_gap")
        _positive(self.max_penetration, f"{path}.max_penetration")


@dataclass(frozen=True)
class Scenario:
    """The root of a scenario file. ``seed`` feeds every random draw."""

    name: str = "default"
    description: str = ""
    seed: int = 0
    scene: SceneSpec = field(default_factory=SceneSpec)
    physics: PhysicsSpec = field(default_factory=PhysicsSpec)
    perception: PerceptionSpec = field(default_factory=PerceptionSpec)
    execution: ExecutionSpec = field(default_factory=ExecutionSpec)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    benchmark: BenchmarkSpec = field(default_factory=BenchmarkSpec)

    def validate(self) -> Scenario:
        if self.seed < 0:
            raise ScenarioError(f"seed={self.seed}; expected a non-negative integer")
        self.scene.validate()
        self.physics.validate()
        self.perception.validate("perception", self.scene)
        self.execution.validate()
        self.grasp.validate()
        self.benchmark.validate()
        return self

    def rng(self, stream: int = 0):
        """A numpy Generator for one independent stream of this scenario's seed."""
        import numpy as np

        return np.random.default_rng([self.seed, stream])


# ---------------------------------------------------------------- validation


def _positive(value: float, path: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"{path}={value}; expected a finite value > 0")


def _nonneg(value: float, path: str) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ScenarioError(f"{path}={value}; expected a finite value >= 0")


# ------------------------------------------------------------ YAML <-> dataclass


def _rpy_constructor(loader: yaml.SafeLoader, node: yaml.Node) -> list[float]:
    data = loader.construct_mapping(node, deep=True)
    if "deg" in data:
        return [math.radians(float(v)) for v in data["deg"]]
    if "rad" in data:
        return [float(v) for v in data["rad"]]
    raise ScenarioError(f"!Rpy needs a 'deg' or 'rad' list, got keys {sorted(data)}")


class _Loader(yaml.SafeLoader):
    pass


_Loader.add_constructor("!Rpy", _rpy_constructor)


def from_dict(cls: type, data: Any, path: str = ""):
    """Build dataclass ``cls`` from plain data, strictly.

    Unknown keys and wrong types raise ScenarioError naming the dotted path.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ScenarioError(
            f"unknown key(s) {', '.join(where + k for k in unknown)}; "
            f"allowed: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for key, value in data.items():
        kwargs[key] = _coerce(hints[key], value, f"{path}.{key}" if path else key)
    return cls(**kwargs)


def _coerce(tp: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, path)
    if origin is Literal:
        if value not in args:
            raise ScenarioError(f"{path}={value!r}; expected one of {', '.join(map(repr, args))}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, path)
            except ScenarioError as e:
                errors.append(str(e))
        raise ScenarioError("; ".join(errors))
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ScenarioError(f"{path}={value!r}; expected a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{path}={value!r}; expected a list of {len(args)} values")
        return tuple(_coerce(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{path}={value!r}; expected a mapping")
        return {
            _coerce(args[0], k, path): _coerce(args[1], v, f"{path}.{k}") for k, v in value.items()
        }
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}={value!r}; expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{path}={value!r}; expected an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{path}={value!r}; expected a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}={value!r}; expected a string")
        return value
    raise ScenarioError(f"{path}: unsupported field type {tp}")  # a schema bug, not user input


def to_dict(obj: Any) -> Any:
    """Plain-data form of a dataclass tree (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def load_scenario(source: str | Path | dict) -> Scenario:
    """Load and validate a scenario from a YAML path, a YAML string, or a dict.

    A bare name such as ``"clutter_3d"`` refers to ``scenarios/<name>.yaml``
    shipped with the project.
    """
    if isinstance(source, dict):
        data = source
    else:
        text = _read_scenario_text(source)
        try:
            data = yaml.load(text, Loader=_Loader)
        except yaml.YAMLError as e:
            raise ScenarioError(f"scenario {source}: malformed YAML: {e}") from None
        if data is None:
            data = {}
    return from_dict(Scenario, data).validate()


def scenario_dirs() -> list[Path]:
    """Folders searched for named scenarios: the project's ``scenarios/``."""
    here = Path(__file__).resolve()
    return [p / "scenarios" for p in here.parents[:3] if (p / "scenarios").is_dir()]


def _read_scenario_text(source: str | Path) -> str:
    if isinstance(source, str) and "\n" in source:
        return source  # inline YAML text, never a path
    path = Path(source)
    if path.suffix not in (".yaml", ".yml") and not path.exists():
        for d in scenario_dirs():
            candidate = d / f"{source}.yaml"
            if candidate.exists():
                path = candidate
                break
        else:
            if ":" in str(source):
                return str(source)  # inline one-line YAML text
            names = sorted(p.stem for d in scenario_dirs() for p in d.glob("*.yaml"))
            raise ScenarioError(
                f"scenario {source!r} not found; expected a YAML path or one of: {', '.join(names)}"
            )
    try:
        return path.read_text()
    except OSError as e:
        raise ScenarioError(f"scenario {str(path)!r} cannot be read: {e.strerror}") from None


def dump_scenario(scenario: Scenario, path: str | Path | None = None) -> str:
    """YAML text of ``scenario``; also written to ``path`` when given."""
    text = yaml.safe_dump(to_dict(scenario), sort_keys=False)
    if path is not None:
        write_text(path, text)
    return text


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path``, raising OutputError (not OSError) on failure."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as e:
        raise OutputError(f"cannot write output {str(path)!r}: {e.strerror}") from None
    return path
