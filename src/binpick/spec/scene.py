"""The scene section: which objects, which bin, when a dropped pile is at rest (SI units)."""

from __future__ import annotations

from dataclasses import dataclass, field

from binpick.errors import ScenarioError
from binpick.spec.checks import int_at_least, nonneg, positive
from binpick.spec.selection import ObjectSelection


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
        positive(self.min_size, f"{path}.min_size")
        positive(self.max_size, f"{path}.max_size")
        if self.min_size > self.max_size:
            raise ScenarioError(
                f"{path}.min_size={self.min_size} > max_size={self.max_size}; expected min <= max"
            )
        positive(self.density, f"{path}.density")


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
            positive(v, f"{path}.inner_size[{i}]")
        positive(self.wall_thickness, f"{path}.wall_thickness")
        positive(self.floor_thickness, f"{path}.floor_thickness")


@dataclass(frozen=True)
class SettleSpec:
    """When a dropped pile counts as settled.

    Every object's speed (m/s, translational; rad/s times a 0.05 m lever for
    rotation) must stay below ``speed_threshold`` for ``hold_time`` seconds.
    The simulation also stops at ``timeout`` simulated seconds: 8 s, because a sphere
    rolling slowly across the top of a pile can take 6-7 s to come to rest.
    redrops: rounds of re-dropping, over the bin's freest part, the objects that ended
        outside the bin and those pressed into another deeper than the scene's
        ``max_penetration`` (the lower of the pair), each round followed by a new settle
        of the whole pile (``timeout`` each); only a pile still failing after them is
        reported as spilled or too deep.
    presettle: first let the pile fall and come near rest under point contact (a
        cheaper step than hydroelastic, with SAP's dissipation raised against bounces),
        then settle it from there at the scenario's own physics, which alone is judged.
        1.4-1.9x faster on 20-object piles (bench_scene); other piles than without it
        (3D only).
    sleep: objects that rest while others still move leave the simulation (their
        joints locked, their contacts with fixtures and with each other filtered) until
        a moving object touches them; once all sleep, all wake and the scenario's own
        physics settles the pile from there, which alone is judged (``scene.sleep``).
        1.2x faster on 20-object piles, 1.9x on 40 and on the slowest piles
        (bench_scene); other piles than without it (3D only).
    """

    speed_threshold: float = 0.01
    hold_time: float = 0.1
    timeout: float = 8.0
    check_period: float = 0.02
    redrops: int = 3
    presettle: bool = False
    sleep: bool = False

    def validate(self, path: str = "scene.settle") -> None:
        positive(self.speed_threshold, f"{path}.speed_threshold")
        nonneg(self.hold_time, f"{path}.hold_time")
        positive(self.timeout, f"{path}.timeout")
        positive(self.check_period, f"{path}.check_period")
        int_at_least(self.redrops, 0, f"{path}.redrops", high=100)


@dataclass(frozen=True)
class FamilySizes:
    """Parameter ranges of the procedural shape families (``models.families``), m and
    kg/m^3. Each object draws every parameter uniformly in its (low, high) range, so a
    benchmark can tune on one range and test on another.

    arm: the length of an L's or a T's two legs (each drawn on its own).
    width: a leg's width, across which a gripper closes; also a ring's band.
    height: the thickness of a plate (L, T) or a ring, along its axis.
    ring_radius: a ring's radius to the middle of its band.
    extent: a superquadric's or a polyhedron's size along each of its three axes (each
        drawn on its own).
    exponent: a superquadric's two shape exponents: near 0 box-like, 1 an ellipsoid,
        2 a double pyramid; within (0, 2], where it is convex.
    vertices: how many points on an ellipsoid a polyhedron is the hull of (a count).
    density: sets the mass.
    """

    arm: tuple[float, float] = (0.05, 0.10)
    width: tuple[float, float] = (0.025, 0.045)
    height: tuple[float, float] = (0.02, 0.05)
    ring_radius: tuple[float, float] = (0.035, 0.06)
    extent: tuple[float, float] = (0.04, 0.09)
    exponent: tuple[float, float] = (0.2, 2.0)
    vertices: tuple[int, int] = (8, 24)
    density: float = 500.0

    def validate(self, path: str = "scene.families") -> None:
        lo, hi = self.exponent
        if not (0.0 < lo <= hi <= 2.0):
            raise ScenarioError(f"{path}.exponent=[{lo}, {hi}]; expected 0 < low <= high <= 2 "
                                "(a superquadric is convex only there)")
        lo, hi = self.vertices
        if not (isinstance(lo, int) and isinstance(hi, int) and 4 <= lo <= hi <= 64):
            raise ScenarioError(f"{path}.vertices=[{lo}, {hi}]; expected whole numbers with "
                                "4 <= low <= high <= 64")
        for name in ("arm", "width", "height", "ring_radius", "extent"):
            lo, hi = getattr(self, name)
            positive(lo, f"{path}.{name}[0]")
            positive(hi, f"{path}.{name}[1]")
            if lo > hi or hi > 1.0:
                raise ScenarioError(f"{path}.{name}=[{lo}, {hi}]; expected 0 < low <= high "
                                    "<= 1 (m)")
        if self.width[0] >= 2 * self.ring_radius[0]:
            raise ScenarioError(f"{path}.width's low {self.width[0]} m must be under twice "
                                f"ring_radius's low {self.ring_radius[0]} m: a ring needs a hole")
        positive(self.density, f"{path}.density")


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
    families: FamilySizes = field(default_factory=FamilySizes)
    bin: BinSpec = field(default_factory=BinSpec)
    settle: SettleSpec = field(default_factory=SettleSpec)
    planar: bool = False
    bin_index: int = 0
    drop_gap: float = 0.005
    max_penetration: float = 0.002

    def validate(self, path: str = "scene") -> None:
        self.objects.validate(f"{path}.objects")
        self.primitives.validate(f"{path}.primitives")
        self.families.validate(f"{path}.families")
        self.bin.validate(f"{path}.bin")
        self.settle.validate(f"{path}.settle")
        if self.settle.presettle and self.planar:
            raise ScenarioError(f"{path}.settle.presettle=True with {path}.planar=True; "
                                "the presettle is for 3D piles only")
        if self.settle.sleep and self.planar:
            raise ScenarioError(f"{path}.settle.sleep=True with {path}.planar=True; "
                                "sleeping is for 3D piles only")
        if self.bin_index not in (0, 1):
            raise ScenarioError(f"{path}.bin_index={self.bin_index}; expected 0 or 1")
        nonneg(self.drop_gap, f"{path}.drop_gap")
        positive(self.max_penetration, f"{path}.max_penetration")
