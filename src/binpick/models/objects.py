"""The object library: named, documented object specs and how to draw them.

Every object is an ``ObjectSpec``: mass, inertia about the centre of mass,
and collision geometry made of primitives (hydroelastic-friendly), plus
an optional visual mesh from drake_models. Frame O is the object's body
frame; all poses and sizes are in metres, in O.

Library names:
- YCB: 003_cracker_box, 004_sugar_box, 005_tomato_soup_can, 006_mustard_bottle,
  009_gelatin_box, 010_potted_meat_can. Mass and inertia are the published YCB
  values; collision geometry is the project's own (boxes and cylinders).
- foam_brick: 0.075 x 0.05 x 0.05 m, 0.028 kg.
- Procedural primitives with random dimensions: box, cylinder, sphere, capsule, ellipsoid.

Sets: ``ycb``, ``primitives`` (the five procedural shapes), ``all`` (every name).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from binpick.errors import ScenarioError
from binpick.spec import ObjectSelection, PrimitiveSizes

ShapeKind = str  # "box" | "cylinder" | "sphere" | "capsule" | "ellipsoid"

# Dimension tuples per shape kind (metres): what ``Shape.size`` holds.
SHAPE_SIZES = {
    "box": ("x", "y", "z"),
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
    "ellipsoid": ("a", "b", "c"),
}


@dataclass(frozen=True)
class Shape:
    """One collision primitive, posed in the object frame O.

    size: per SHAPE_SIZES[kind], metres. Cylinder and capsule axes are S's z.
    p_OS: m, position of the shape frame S in O. rpy_OS: rad, roll-pitch-yaw of S in O.
    """

    kind: ShapeKind
    size: tuple[float, ...]
    p_OS: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_OS: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if self.kind not in SHAPE_SIZES:
            raise ScenarioError(
                f"shape kind {self.kind!r}; expected one of {', '.join(SHAPE_SIZES)}"
            )
        if len(self.size) != len(SHAPE_SIZES[self.kind]):
            raise ScenarioError(
                f"{self.kind} size {self.size}; expected {len(SHAPE_SIZES[self.kind])} values "
                f"({', '.join(SHAPE_SIZES[self.kind])})"
            )
        if not all(math.isfinite(s) and s > 0 for s in self.size):
            raise ScenarioError(f"{self.kind} size {self.size}; expected dimensions > 0 (metres)")

    @property
    def bounding_radius(self) -> float:
        """m, radius of a sphere about S's origin that contains the shape."""
        s = self.size
        if self.kind == "box":
            return 0.5 * math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2)
        if self.kind == "cylinder":
            return math.hypot(s[0], 0.5 * s[1])
        if self.kind == "capsule":
            return s[0] + 0.5 * s[1]
        return max(s)  # sphere, ellipsoid

    @property
    def volume(self) -> float:
        """m^3."""
        s = self.size
        if self.kind == "box":
            return s[0] * s[1] * s[2]
        if self.kind == "cylinder":
            return math.pi * s[0] ** 2 * s[1]
        if self.kind == "sphere":
            return 4.0 / 3.0 * math.pi * s[0] ** 3
        if self.kind == "capsule":
            return math.pi * s[0] ** 2 * s[1] + 4.0 / 3.0 * math.pi * s[0] ** 3
        return 4.0 / 3.0 * math.pi * s[0] * s[1] * s[2]


@dataclass(frozen=True)
class VisualMesh:
    """A visual mesh from drake_models, posed in O (the SDF's visual pose)."""

    url: str
    p_OV: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_OV: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ObjectSpec:
    """A rigid object: name, mass (kg), inertia about Cm in O (kg m^2), geometry.

    inertia: (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the centre of mass, in O.
    p_OCm: m, centre of mass in O.
    visual: a drake_models mesh, or None to draw the collision shapes.
    color: RGBA in [0, 1], used when drawing collision shapes.
    hydroelastic_modulus: Pa, this object's own stiffness (foam is far softer than
        cardboard or tin); None uses the scenario's physics.hydroelastic_modulus.
    """

    name: str
    mass: float
    inertia: tuple[float, float, float, float, float, float]
    collision: tuple[Shape, ...]
    p_OCm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    visual: VisualMesh | None = None
    color: tuple[float, float, float, float] = (0.8, 0.5, 0.2, 1.0)
    description: str = ""
    hydroelastic_modulus: float | None = None

    @property
    def bounding_radius(self) -> float:
        """m, radius of a sphere about O's origin that contains every collision shape."""
        return max(float(np.linalg.norm(s.p_OS)) + s.bounding_radius for s in self.collision)

    @property
    def volume(self) -> float:
        """m^3, summed over collision shapes (overlaps counted twice)."""
        return sum(s.volume for s in self.collision)

    def scaled(self, mass: float) -> ObjectSpec:
        """The same object with ``mass`` kg, inertia scaled with it."""
        k = mass / self.mass
        return _replace(self, mass=mass, inertia=tuple(k * v for v in self.inertia))


def _replace(spec: ObjectSpec, **changes) -> ObjectSpec:
    return replace(spec, **changes)


# ------------------------------------------------------------------ inertia


def solid_inertia(shape: Shape, mass: float) -> tuple[float, ...]:
    """Principal inertia (Ixx, Iyy, Izz, 0, 0, 0) of a uniform solid about its centre, in S."""
    s = shape.size
    if shape.kind == "box":
        x, y, z = s
        d = (y * y + z * z, x * x + z * z, x * x + y * y)
        return tuple(mass * v / 12.0 for v in d) + (0.0, 0.0, 0.0)
    if shape.kind == "sphere":
        i = 0.4 * mass * s[0] ** 2
        return (i, i, i, 0.0, 0.0, 0.0)
    if shape.kind == "ellipsoid":
        a, b, c = s
        return (mass * (b * b + c * c) / 5, mass * (a * a + c * c) / 5, mass * (a * a + b * b) / 5,
                0.0, 0.0, 0.0)
    if shape.kind == "cylinder":
        r, h = s
        ixx = mass * (3 * r * r + h * h) / 12.0
        return (ixx, ixx, 0.5 * mass * r * r, 0.0, 0.0, 0.0)
    # capsule: cylinder plus two hemispheres, masses split by volume.
    r, h = s
    v_cyl, v_sph = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
    m_cyl, m_sph = mass * v_cyl / (v_cyl + v_sph), mass * v_sph / (v_cyl + v_sph)
    izz = 0.5 * m_cyl * r * r + 0.4 * m_sph * r * r
    # Hemisphere centroids sit 3r/8 from the flat face; parallel-axis to the middle.
    ixx = (m_cyl * (3 * r * r + h * h) / 12.0
           + m_sph * (0.4 * r * r + h * h / 4 + 3 * h * r / 8))
    return (ixx, ixx, izz, 0.0, 0.0, 0.0)


def _primitive(name: str, shape: Shape, density: float, color, description: str) -> ObjectSpec:
    mass = density * shape.volume
    return ObjectSpec(name=name, mass=mass, inertia=solid_inertia(shape, mass),
                      collision=(shape,), color=color, description=description)


# --------------------------------------------------------------- the library

FOAM_MODULUS = 5e6  # Pa; a stiff foam. At cardboard stiffness the 28 g brick gets ejected.
_YCB_MESH = "package://drake_models/ycb/meshes/{}_textured.gltf"
_HALF_PI = 1.57  # the SDFs' own rounding of pi/2 in their visual poses


def _ycb(name, mass, inertia, shapes, p_OV, rpy_OV, description) -> ObjectSpec:
    return ObjectSpec(
        name=name, mass=mass, inertia=inertia + (0.0, 0.0, 0.0), collision=tuple(shapes),
        visual=VisualMesh(_YCB_MESH.format(name), p_OV, rpy_OV), description=description,
    )


def _fixed_objects() -> dict[str, ObjectSpec]:
    """Objects with fixed geometry. YCB frames follow drake_models' SDFs (+y toward the bottom)."""
    box = lambda x, y, z, p=(0.0, 0.0, 0.0): Shape("box", (x, y, z), p)  # noqa: E731
    along_y = (-_HALF_PI, 0.0, 0.0)  # turns a cylinder's z axis onto O's y axis
    return {
        "003_cracker_box": _ycb(
            "003_cracker_box", 0.411, (0.001736, 0.001098, 0.002481),
            [box(0.158, 0.2074, 0.0658)], (-0.014, 0.103, 0.013), (_HALF_PI, -_HALF_PI, 0.0),
            "YCB cracker box, 0.158 x 0.207 x 0.066 m, 0.411 kg"),
        "004_sugar_box": _ycb(
            "004_sugar_box", 0.514, (0.001418, 0.000455, 0.001699),
            [box(0.0867, 0.1703, 0.0391)], (-0.018, 0.088, 0.0039), (-0.77, -1.52, 2.36),
            "YCB sugar box, 0.087 x 0.170 x 0.039 m, 0.514 kg"),
        "005_tomato_soup_can": _ycb(
            "005_tomato_soup_can", 0.349, (0.000402, 0.000200, 0.000402),
            [Shape("cylinder", (0.03185, 0.0999), rpy_OS=along_y)],
            (-0.0018, 0.051, -0.084), (_HALF_PI, 0.13, 0.0),
            "YCB tomato soup can, radius 0.032 m, length 0.100 m, 0.349 kg"),
        "006_mustard_bottle": _ycb(
            "006_mustard_bottle", 0.603, (0.002009, 0.000633, 0.002302),
            # Body box plus a cylinder for the cap, which the body box leaves out.
            [box(0.09, 0.1603, 0.0522, (0.0, 0.015, 0.0)),
             Shape("cylinder", (0.014, 0.03), (0.0, -0.08, 0.0), along_y)],
            (0.0049, 0.092, 0.027), (_HALF_PI, -0.40, 0.0),
            "YCB mustard bottle, body 0.090 x 0.160 x 0.052 m plus cap, 0.603 kg"),
        "009_gelatin_box": _ycb(
            "009_gelatin_box", 0.097, (0.000050, 0.000072, 0.000108),
            [box(0.0832, 0.0671, 0.024)], (-0.0029, 0.024, -0.015), (-0.0085, -0.002, 1.34),
            "YCB gelatin box, 0.083 x 0.067 x 0.024 m, 0.097 kg"),
        "010_potted_meat_can": _ycb(
            "010_potted_meat_can", 0.370, (0.000317, 0.000421, 0.000533),
            [box(0.0956, 0.0775, 0.0516)], (0.034, 0.039, 0.025), (_HALF_PI, 0.052, 0.0),
            "YCB potted meat can, 0.096 x 0.078 x 0.052 m, 0.370 kg"),
        "foam_brick": _replace(_primitive(
            "foam_brick", Shape("box", (0.075, 0.05, 0.05)), 0.028 / (0.075 * 0.05 * 0.05),
            (0.9, 0.3, 0.2, 1.0), "Foam brick, 0.075 x 0.05 x 0.05 m, 0.028 kg"),
            hydroelastic_modulus=FOAM_MODULUS),
    }


def _random_primitive(kind: str, sizes: PrimitiveSizes, rng: np.random.Generator) -> ObjectSpec:
    """A primitive of ``kind`` with dimensions drawn uniformly from ``sizes``."""
    lo, hi = sizes.min_size, sizes.max_size
    draw = lambda n: tuple(float(v) for v in rng.uniform(lo, hi, n))  # noqa: E731
    color = tuple(float(c) for c in rng.uniform(0.2, 0.95, 3)) + (1.0,)
    if kind == "box":
        shape = Shape("box", draw(3))
    elif kind == "sphere":
        shape = Shape("sphere", (0.5 * draw(1)[0],))
    elif kind == "ellipsoid":
        shape = Shape("ellipsoid", tuple(0.5 * d for d in draw(3)))
    else:  # cylinder, capsule: diameter and length each in [lo, hi]
        d, length = draw(2)
        shape = Shape(kind, (0.5 * d, length if kind == "cylinder" else max(length - d, lo / 2)))
    dims = " x ".join(f"{v:.3f}" for v in shape.size)
    return _primitive(kind, shape, sizes.density, color, f"random {kind}, size {dims} m")


YCB = ("003_cracker_box", "004_sugar_box", "005_tomato_soup_can", "006_mustard_bottle",
       "009_gelatin_box", "010_potted_meat_can")
PRIMITIVES = ("box", "cylinder", "sphere", "capsule", "ellipsoid")
FIXED = YCB + ("foam_brick",)
SETS: dict[str, tuple[str, ...]] = {
    "ycb": YCB,
    "primitives": PRIMITIVES,
    "all": FIXED + PRIMITIVES,
}
NAMES = FIXED + PRIMITIVES

_FIXED_CACHE: dict[str, ObjectSpec] = {}


def make_object(name: str, rng: np.random.Generator,
                sizes: PrimitiveSizes | None = None) -> ObjectSpec:
    """The library object ``name``; primitives draw their dimensions from ``rng``."""
    if name in PRIMITIVES:
        return _random_primitive(name, sizes or PrimitiveSizes(), rng)
    if not _FIXED_CACHE:
        _FIXED_CACHE.update(_fixed_objects())
    if name not in _FIXED_CACHE:
        raise ScenarioError(f"unknown object {name!r}; expected one of {', '.join(NAMES)}")
    return _FIXED_CACHE[name]


def _expand(key: str, path: str) -> tuple[str, ...]:
    """A set name or an object name, as a tuple of object names."""
    if key in SETS:
        return SETS[key]
    if key in NAMES:
        return (key,)
    raise ScenarioError(
        f"{path}={key!r} is neither an object nor a set; objects: {', '.join(NAMES)}; "
        f"sets: {', '.join(SETS)}"
    )


def selection_weights(selection: ObjectSelection) -> dict[str, float]:
    """Probability of each object name under ``selection`` (sums to 1)."""
    weights: dict[str, float] = {}
    if selection.mix:
        for key, w in selection.mix.items():
            names = _expand(key, f"scene.objects.mix.{key}")
            for n in names:  # a set's weight is shared among its members
                weights[n] = weights.get(n, 0.0) + w / len(names)
    elif selection.names:
        for i, key in enumerate(selection.names):
            for n in _expand(key, f"scene.objects.names[{i}]"):
                weights[n] = weights.get(n, 0.0) + 1.0
    else:
        for n in _expand(selection.set, "scene.objects.set"):
            weights[n] = 1.0
    total = sum(weights.values())
    return {n: w / total for n, w in weights.items() if w > 0}


def draw_objects(selection: ObjectSelection, rng: np.random.Generator,
                 sizes: PrimitiveSizes | None = None,
                 mass_of: Callable[[ObjectSpec], float] | None = None) -> list[ObjectSpec]:
    """Draw ``selection.count`` objects; ``mass_of`` may override each object's mass (kg)."""
    selection.validate()
    weights = selection_weights(selection)
    names = list(weights)
    picks = rng.choice(len(names), size=selection.count, p=np.array([weights[n] for n in names]))
    objects = [make_object(names[i], rng, sizes) for i in picks]
    if mass_of is not None:
        objects = [o.scaled(mass_of(o)) for o in objects]
    return objects


@dataclass(frozen=True)
class LibraryEntry:
    """One row of the documented library (for ``binpick objects`` and the README)."""

    name: str
    sets: tuple[str, ...] = field(default_factory=tuple)
    description: str = ""


def library() -> list[LibraryEntry]:
    """Every library name with its sets and description."""
    rng = np.random.default_rng(0)
    out = []
    for name in NAMES:
        sets = tuple(s for s, members in SETS.items() if name in members)
        desc = (make_object(name, rng).description if name in FIXED
                else f"procedural {name}, dimensions drawn from scene.primitives")
        out.append(LibraryEntry(name, sets, desc))
    return out
