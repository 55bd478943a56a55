"""The object library: named, documented object specs and how to draw them.

Every object is an ``ObjectSpec``: mass, inertia about the centre of mass,
and collision geometry made of primitives (``binpick.models.shapes``,
hydroelastic-friendly), plus an optional visual mesh from drake_models.
Frame O is the object's body frame; all poses and sizes are in metres, in O.

Library names:
- YCB (``binpick.models.ycb``): 003_cracker_box, 004_sugar_box, 005_tomato_soup_can,
  006_mustard_bottle, 009_gelatin_box, 010_potted_meat_can.
- foam_brick: 0.075 x 0.05 x 0.05 m, 0.028 kg.
- Procedural primitives with random dimensions, one per shape kind: box, cylinder,
  sphere, capsule, ellipsoid.

Sets: ``ycb``, ``primitives`` (the procedural shapes), ``all`` (every name).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from binpick.errors import ScenarioError
from binpick.models.families import FAMILIES, family_shapes
from binpick.models.shapes import KINDS, Shape, ShapeKind, solid_inertia
from binpick.models.user_objects import USER_SET, user_names, user_objects
from binpick.models.ycb import YCB, YCB_OBJECTS, YcbObject
from binpick.spec import FamilySizes, ObjectSelection, PrimitiveSizes

__all__ = [
    "FIXED", "FOAM_MODULUS", "NAMES", "PRIMITIVES", "SETS", "YCB", "LibraryEntry",
    "ObjectSpec", "Shape", "ShapeKind", "VisualMesh", "draw_objects", "library",
    "all_names", "all_sets", "make_object", "selection_weights", "solid_inertia",
]


@dataclass(frozen=True)
class VisualMesh:
    """A visual mesh from drake_models, posed in O (the SDF's visual pose)."""

    url: str
    p_OV: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_OV: tuple[float, float, float] = (0.0, 0.0, 0.0)


# Limits for objects read from files: far beyond any real bin-picking object.
MAX_MASS = 1000.0  # kg
MAX_LENGTH = 10.0  # m, any size or offset (and rad, any angle)


@dataclass(frozen=True)
class ObjectSpec:
    """A rigid object: name, mass (kg), inertia about Cm in O (kg m^2), geometry.

    inertia: (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the centre of mass, in O.
    p_OCm: m, centre of mass in O.
    visual: a drake_models mesh, or None to draw the collision shapes.
    color: RGBA in [0, 1], used when drawing collision shapes.
    hydroelastic_modulus: Pa, this object's own stiffness (foam is far softer than
        cardboard or tin); None uses the scenario's physics.hydroelastic_modulus.
    friction: this object's Coulomb coefficient (static and dynamic); None uses the
        scenario's physics.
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
    friction: float | None = None

    @property
    def bounding_radius(self) -> float:
        """m, radius of a sphere about O's origin that contains every collision shape."""
        return max(s.bounding_radius_O for s in self.collision)

    @property
    def volume(self) -> float:
        """m^3, summed over collision shapes (overlaps counted twice)."""
        return sum(s.volume for s in self.collision)

    def validate(self, path: str) -> ObjectSpec:
        """ScenarioError naming the field of an object no simulator should get (objects
        read from a file: the library's own are right by construction)."""
        if not self.collision:
            raise ScenarioError(f"{path}.collision is empty; expected at least one shape")
        for i, shape in enumerate(self.collision):
            lengths = [shape.size[k] for k in KINDS[shape.kind].length_dims()]
            for name, v in (("size", lengths), ("p_OS", shape.p_OS), ("rpy_OS", shape.rpy_OS)):
                if not all(math.isfinite(x) and abs(x) <= MAX_LENGTH for x in v):
                    raise ScenarioError(f"{path}.collision[{i}].{name}={list(v)}; expected "
                                        f"finite values within {MAX_LENGTH} (m, rad)")
        if not (math.isfinite(self.mass) and 0.0 < self.mass <= MAX_MASS):
            raise ScenarioError(f"{path}.mass={self.mass}; expected a mass in (0, {MAX_MASS}] kg")
        xx, yy, zz, xy, xz, yz = np.asarray(self.inertia, float)
        finite = np.all(np.isfinite(self.inertia))
        moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
                                     if finite else np.eye(3))
        # Principal moments >= 0 and each at most the sum of the other two (a real body).
        if not (finite and moments[0] >= 0 and moments[2] <= moments[0] + moments[1] + 1e-12):
            raise ScenarioError(f"{path}.inertia={list(self.inertia)}; expected the inertia "
                                "of a real body (finite, principal moments >= 0, triangle "
                                "inequality)")
        if not all(math.isfinite(x) and abs(x) <= MAX_LENGTH for x in self.p_OCm):
            raise ScenarioError(f"{path}.p_OCm={list(self.p_OCm)}; expected a finite point (m)")
        if not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in self.color):
            raise ScenarioError(f"{path}.color={list(self.color)}; expected RGBA in [0, 1]")
        E = self.hydroelastic_modulus
        if E is not None and not (math.isfinite(E) and E > 0):
            raise ScenarioError(f"{path}.hydroelastic_modulus={E}; expected a modulus > 0 Pa")
        mu = self.friction
        if mu is not None and not (math.isfinite(mu) and 0.0 <= mu <= 10.0):
            raise ScenarioError(f"{path}.friction={mu}; expected a coefficient in [0, 10]")
        return self

    def scaled(self, mass: float) -> ObjectSpec:
        """The same object with ``mass`` kg, inertia scaled with it."""
        k = mass / self.mass
        return replace(self, mass=mass, inertia=tuple(k * v for v in self.inertia))


# --------------------------------------------------------------- the library


def _primitive(name: str, shape: Shape, density: float, color, description: str) -> ObjectSpec:
    mass = density * shape.volume
    return ObjectSpec(name=name, mass=mass, inertia=solid_inertia(shape, mass),
                      collision=(shape,), color=color, description=description)


def primitive_object(name: str, kind: str, size: tuple[float, ...], mass: float,
                     color=(0.8, 0.5, 0.2, 1.0)) -> ObjectSpec:
    """A solid primitive of ``kind`` and ``size`` (m, as the shape takes it), ``mass`` kg."""
    if kind not in KINDS:
        raise ScenarioError(f"kind={kind!r}; expected one of {', '.join(KINDS)}")
    shape = Shape(kind, tuple(size))
    return replace(_primitive(name, shape, 1.0, tuple(color), f"{kind} {list(size)} m"),
                   mass=mass, inertia=solid_inertia(shape, mass)).validate(name)


FOAM_MODULUS = 5e6  # Pa; a stiff foam. At cardboard stiffness the 28 g brick gets ejected.


def _ycb_spec(row: YcbObject) -> ObjectSpec:
    return ObjectSpec(
        name=row.name, mass=row.mass, inertia=row.inertia + (0.0, 0.0, 0.0),
        collision=row.collision, visual=VisualMesh(row.mesh_url, row.p_OV, row.rpy_OV),
        description=row.description,
    )


def _fixed_objects() -> dict[str, ObjectSpec]:
    """Objects with fixed geometry: the YCB table and the foam brick."""
    objects = {row.name: _ycb_spec(row) for row in YCB_OBJECTS}
    objects["foam_brick"] = replace(_primitive(
        "foam_brick", Shape("box", (0.075, 0.05, 0.05)), 0.028 / (0.075 * 0.05 * 0.05),
        (0.9, 0.3, 0.2, 1.0), "Foam brick, 0.075 x 0.05 x 0.05 m, 0.028 kg"),
        hydroelastic_modulus=FOAM_MODULUS)
    return objects


def _random_primitive(kind: str, sizes: PrimitiveSizes, rng: np.random.Generator) -> ObjectSpec:
    """A primitive of ``kind`` whose overall sizes are drawn uniformly from ``sizes``."""
    color = tuple(float(c) for c in rng.uniform(0.2, 0.95, 3)) + (1.0,)
    shape = Shape(kind, KINDS[kind].random_size(sizes.min_size, sizes.max_size, rng))
    dims = " x ".join(f"{v:.3f}" for v in shape.size)
    return _primitive(kind, shape, sizes.density, color, f"random {kind}, size {dims} m")


def _family_object(name: str, sizes: FamilySizes, rng: np.random.Generator) -> ObjectSpec:
    """An object of the procedural family ``name``, its parameters drawn from ``sizes``."""
    shapes, mass, inertia, params = family_shapes(name, sizes, rng)
    color = tuple(float(c) for c in rng.uniform(0.2, 0.95, 3)) + (1.0,)
    text = ", ".join(f"{k} {v:.2f}" if k in ("e1", "e2") else f"{k} {v}" if k == "vertices"
                     else f"{k} {1e3 * v:.0f} mm" for k, v in params.items())
    return ObjectSpec(name=name, mass=mass, inertia=inertia, collision=shapes, color=color,
                      description=f"random {name.replace('_', '-')}: {text}")


PRIMITIVES = tuple(k for k, cls in KINDS.items() if cls.procedural)  # one per kind, named after it
FIXED = YCB + ("foam_brick",)
# The families are a set of their own, outside "all": the published "all" figures stay
# those of the same objects.
SETS: dict[str, tuple[str, ...]] = {
    "ycb": YCB,
    "primitives": PRIMITIVES,
    "all": FIXED + PRIMITIVES,
    "families": FAMILIES,
}
NAMES = FIXED + PRIMITIVES + FAMILIES

_FIXED_CACHE: dict[str, ObjectSpec] = {}


def make_object(name: str, rng: np.random.Generator,
                sizes: PrimitiveSizes | None = None,
                families: FamilySizes | None = None) -> ObjectSpec:
    """The library object ``name``; primitives and family objects draw their dimensions
    from ``rng``."""
    if name in PRIMITIVES:
        return _random_primitive(name, sizes or PrimitiveSizes(), rng)
    if name in FAMILIES:
        return _family_object(name, families or FamilySizes(), rng)
    if not _FIXED_CACHE:
        _FIXED_CACHE.update(_fixed_objects())
    if name in _FIXED_CACHE:
        return _FIXED_CACHE[name]
    mine = user_objects()
    if name not in mine:
        raise ScenarioError(f"unknown object {name!r}; expected one of "
                            f"{', '.join(all_names())}")
    return mine[name]


def all_names() -> tuple[str, ...]:
    """The library's objects and the user library's (``binpick objects add``)."""
    return NAMES + user_names()


def all_sets() -> dict[str, tuple[str, ...]]:
    """The library's sets, and ``user`` (every user object) when there is one."""
    mine = user_names()
    return {**SETS, USER_SET: mine} if mine else dict(SETS)


def _expand(key: str, path: str) -> tuple[str, ...]:
    """A set name or an object name, as a tuple of object names."""
    sets = all_sets()
    if key in sets:
        return sets[key]
    if key in all_names():
        return (key,)
    raise ScenarioError(
        f"{path}={key!r} is neither an object nor a set; objects: {', '.join(all_names())}; "
        f"sets: {', '.join(sets)}"
    )


def selection_weights(selection: ObjectSelection,
                      path: str = "scene.objects") -> dict[str, float]:
    """Probability of each object name under ``selection`` (sums to 1); unknown names are
    refused with the selection's ``path``."""
    weights: dict[str, float] = {}
    if selection.mix:
        for key, w in selection.mix.items():
            names = _expand(key, f"{path}.mix.{key}")
            for n in names:  # a set's weight is shared among its members
                weights[n] = weights.get(n, 0.0) + w / len(names)
    elif selection.names:
        for i, key in enumerate(selection.names):
            for n in _expand(key, f"{path}.names[{i}]"):
                weights[n] = weights.get(n, 0.0) + 1.0
    else:
        for n in _expand(selection.set, f"{path}.set"):
            weights[n] = 1.0
    total = sum(weights.values())
    return {n: w / total for n, w in weights.items() if w > 0}


def check_names(names, path: str) -> None:
    """ScenarioError naming the first of ``names`` that is no library object."""
    known = all_names()
    for name in names:
        if name not in known:
            raise ScenarioError(f"{path}.{name}: unknown object; expected one of "
                                f"{', '.join(known)}")


def draw_objects(selection: ObjectSelection, rng: np.random.Generator,
                 sizes: PrimitiveSizes | None = None,
                 mass_of: Callable[[ObjectSpec], float] | None = None,
                 families: FamilySizes | None = None,
                 path: str = "scene.objects") -> list[ObjectSpec]:
    """Draw ``selection.count`` objects; ``mass_of`` may override each object's mass (kg).
    ``path`` names the selection in errors."""
    selection.validate(path)
    weights = selection_weights(selection, path)
    names = list(weights)
    picks = rng.choice(len(names), size=selection.count, p=np.array([weights[n] for n in names]))
    objects = [make_object(names[i], rng, sizes, families) for i in picks]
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
    sets = all_sets()
    for name in all_names():
        member_of = tuple(s for s, members in sets.items() if name in members)
        desc = (f"procedural {name}, dimensions drawn from scene.primitives"
                if name in PRIMITIVES else
                f"procedural {name.replace('_', '-')}, parameters drawn from scene.families"
                if name in FAMILIES else make_object(name, rng).description)
        out.append(LibraryEntry(name, member_of, desc))
    return out
