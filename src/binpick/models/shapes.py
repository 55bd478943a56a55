"""Collision primitives: one Geometry class per shape kind, and the posed Shape.

Everything that depends on a shape's kind lives in its Geometry class: the
dimensions it takes, volume, surface area, inertia, bounding radius, extents
and support, inside tests, surface sampling with normals, ray casts with
normals, the Drake geometry, the hydroelastic mesh's resolution, point-contact
corner points and how a procedural object draws its dimensions. ``KINDS``
maps each kind's name to its class; adding a kind means adding one class here.

A ``Shape`` is the posed, serialisable record (kind, size, pose of its frame S
in the object frame O). It forwards to its kind's Geometry. All quantities
are in S, in metres (kg m^2 for inertia), unless stated.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path
from typing import ClassVar

import numpy as np

from binpick.errors import ScenarioError

ShapeKind = str  # a key of KINDS: box, cylinder, sphere, capsule, ellipsoid, convex, ...

KINDS: dict[str, type[Geometry]] = {}

_EPS = 1e-12  # below this a ray direction component counts as parallel


def _register(cls: type[Geometry]) -> type[Geometry]:
    KINDS[cls.kind] = cls
    return cls


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _draw(rng: np.random.Generator, lo: float, hi: float, n: int) -> tuple[float, ...]:
    return tuple(float(v) for v in rng.uniform(lo, hi, n))


def _drake():
    # pydrake costs ~0.3 s to import; only registering geometry needs it, not
    # the object library (``binpick objects``) or the analytic maths.
    import pydrake.geometry

    return pydrake.geometry


class Geometry(ABC):
    """A shape kind's geometry in its own frame S; subclasses are frozen dataclasses whose
    fields are the kind's dimensions (metres)."""

    kind: ClassVar[str]
    procedural: ClassVar[bool] = True  # a library primitive drawn with random sizes
    uses_mesh: ClassVar[bool] = False  # built from the Shape's mesh file

    @classmethod
    def dims(cls) -> tuple[str, ...]:
        """The names of the dimensions a Shape's ``size`` holds, in order."""
        return tuple(f.name for f in fields(cls))

    @property
    def size(self) -> tuple[float, ...]:
        return tuple(getattr(self, f.name) for f in fields(self))

    @classmethod
    def length_dims(cls) -> tuple[int, ...]:
        """Which of ``size``'s entries are lengths (m); the others are counts, exponents or
        seeds, which ``check_size`` checks."""
        return tuple(range(len(cls.dims())))

    @classmethod
    def check_size(cls, size: tuple[float, ...]) -> None:
        """ScenarioError for a ``size`` (positive and finite already) the kind cannot take;
        any positive size is a valid box, cylinder, sphere, capsule or ellipsoid."""
        return None

    @property
    @abstractmethod
    def volume(self) -> float:
        """m^3."""

    @property
    @abstractmethod
    def surface_area(self) -> float:
        """m^2."""

    @property
    @abstractmethod
    def bounding_radius(self) -> float:
        """m, radius of a sphere about S's origin that contains the shape."""

    @property
    @abstractmethod
    def half_extents(self) -> np.ndarray:
        """(3,) m, half-sizes of the shape's bounding box in S (centred on S's origin)."""

    @property
    @abstractmethod
    def feature_radius(self) -> float:
        """m, the smallest feature the hydroelastic mesh must resolve: the tightest round
        radius for round kinds, the smallest dimension otherwise."""

    @abstractmethod
    def inertia(self, mass: float) -> tuple[float, ...]:
        """(Ixx, Iyy, Izz, 0, 0, 0): principal inertia of a uniform solid of ``mass`` kg
        about its centre (S's origin), in S."""

    @abstractmethod
    def support(self, u_S: np.ndarray) -> float:
        """m, the largest p . u over the shape for a unit vector u_S (3,) in S. Every kind is
        symmetric about S's origin, so this is also the half-width along u."""

    @abstractmethod
    def contains(self, p_S: np.ndarray, shrink: float = 0.0, strict: bool = False) -> np.ndarray:
        """(N,) bool: points p_S (N, 3) inside the shape with each dimension reduced by
        ``shrink`` m (round kinds and boxes: the surface moved inward by ``shrink``).
        Points on the surface count unless ``strict``."""

    @abstractmethod
    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(p_S, n_S): ``n`` points (n, 3) on the surface and their outward unit normals."""

    @abstractmethod
    def ray_cast(self, o_S: np.ndarray, d_S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where rays (origins o_S (R, 3), unit directions d_S (R, 3)) enter the shape.

        Returns (R,) distance t (inf for a miss, and for rays that start inside)
        and (R, 3) outward unit normals at the entry (meaningless for a miss).
        """

    @abstractmethod
    def drake_shape(self):
        """The pydrake.geometry Shape with these dimensions."""

    @classmethod
    @abstractmethod
    def random_size(cls, lo: float, hi: float, rng: np.random.Generator) -> tuple[float, ...]:
        """Dimensions of a procedural object whose overall sizes (edges, diameters,
        lengths; m) are drawn uniformly from [lo, hi] with ``rng``."""

    def corner_points(self) -> np.ndarray:
        """(K, 3) points on edges or corners where point contact needs support points.

        Point contact reports one deepest point per pair, so a shape resting on a
        flat face rocks and sinks unless small spheres there give it a support
        polygon. Kinds with no flat face have none: (0, 3).
        """
        return np.zeros((0, 3))

    def hydro_resolution(self, chord_tolerance: float) -> float:
        """m, the tetrahedral mesh's edge length for a compliant hydroelastic shape.

        Chosen so the mesh's chordal error on a radius r (``feature_radius``) stays
        below ``chord_tolerance`` m (edge ~ 2 sqrt(2 tol r)): the mesh is inscribed in
        the true shape, which therefore penetrates by up to that error. Coarser is faster.
        """
        return 2.0 * float(np.sqrt(2.0 * chord_tolerance * self.feature_radius))


# ------------------------------------------------------------------ ray casts
# Vectorised over rays, in S; unit directions; entries only (a ray starting
# inside reports no hit: callers start rays outside).


def _outside_only(t, hit, n, start_inside):
    ok = hit & ~start_inside & (t >= 0)
    return np.where(ok, t, np.inf), n


def _ray_sphere(o, d, r):
    b = np.einsum("ij,ij->i", o, d)
    c = np.einsum("ij,ij->i", o, o) - r * r
    disc = b * b - c
    hit = disc >= 0
    t = np.where(hit, -b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    n = (o + np.where(hit, t, 0.0)[:, None] * d) / r
    return _outside_only(t, hit, n, c <= 0)


def _ray_box(o, d, half):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(d) < _EPS, _EPS, d)
        t1, t2 = (-half - o) * inv, (half - o) * inv
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    axis = np.argmax(near, axis=1)
    t_near, t_far = near.max(axis=1), far.min(axis=1)
    hit = t_near <= t_far
    n = np.zeros_like(o)
    rows = np.arange(len(o))
    n[rows, axis] = -np.sign(d[rows, axis])
    inside = np.all(np.abs(o) <= half, axis=1)
    return _outside_only(t_near, hit, n, inside)


def _ray_cylinder(o, d, r, length):
    h = 0.5 * length
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1]
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - r * r
    disc = b * b - a * c
    parallel = a < _EPS
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ts0 = np.where(parallel, np.where(c <= 0, -np.inf, np.inf), (-b - sq) / a)
        ts1 = np.where(parallel, np.where(c <= 0, np.inf, -np.inf), (-b + sq) / a)
        dz = np.where(np.abs(d[:, 2]) < _EPS, _EPS, d[:, 2])
        tz1, tz2 = (-h - o[:, 2]) / dz, (h - o[:, 2]) / dz
    ts0 = np.where(~parallel & (disc < 0), np.inf, ts0)
    tz0, tz_1 = np.minimum(tz1, tz2), np.maximum(tz1, tz2)
    t_near, t_far = np.maximum(ts0, tz0), np.minimum(ts1, tz_1)
    hit = t_near <= t_far
    p = o + np.where(np.isfinite(t_near), t_near, 0.0)[:, None] * d
    side = ts0 >= tz0
    n = np.where(side[:, None], np.column_stack([p[:, 0] / r, p[:, 1] / r, np.zeros(len(p))]),
                 np.column_stack([np.zeros((len(p), 2)), -np.sign(dz)]))
    inside = (c <= 0) & (np.abs(o[:, 2]) <= h)
    return _outside_only(t_near, hit, n, inside)


def _ray_ellipsoid(o, d, abc):
    abc = np.asarray(abc)
    os_, ds = o / abc, d / abc
    a = np.einsum("ij,ij->i", ds, ds)
    b = np.einsum("ij,ij->i", os_, ds)
    c = np.einsum("ij,ij->i", os_, os_) - 1.0
    disc = b * b - a * c
    hit = disc >= 0
    t = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0.0))) / a, np.inf)
    g = (o + np.where(np.isfinite(t), t, 0.0)[:, None] * d) / abc**2
    n = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), _EPS)
    return _outside_only(t, hit, n, c <= 0)


def _ray_capsule(o, d, r, length):
    # The union of a finite cylinder and two end spheres; the union's entry is the earliest.
    cands = [_ray_cylinder(o, d, r, length)]
    for z in (-0.5 * length, 0.5 * length):
        cands.append(_ray_sphere(o - [0.0, 0.0, z], d, r))
    ts = np.stack([c[0] for c in cands])
    k = np.argmin(ts, axis=0)
    ns = np.stack([c[1] for c in cands])
    return ts[k, np.arange(len(o))], ns[k, np.arange(len(o))]


def _less(strict: bool):
    return np.less if strict else np.less_equal


# ------------------------------------------------------------------ the kinds


@_register
@dataclass(frozen=True)
class Box(Geometry):
    """Edges x, y, z along S's axes, centred on S's origin."""

    kind: ClassVar[str] = "box"
    x: float
    y: float
    z: float

    @property
    def volume(self) -> float:
        return self.x * self.y * self.z

    @property
    def surface_area(self) -> float:
        x, y, z = self.size
        return 2.0 * (x * y + y * z + x * z)

    @property
    def bounding_radius(self) -> float:
        return 0.5 * math.sqrt(self.x ** 2 + self.y ** 2 + self.z ** 2)

    @property
    def half_extents(self) -> np.ndarray:
        return 0.5 * np.array(self.size)

    @property
    def feature_radius(self) -> float:
        return min(self.size)

    def inertia(self, mass: float) -> tuple[float, ...]:
        x, y, z = self.size
        d = (y * y + z * z, x * x + z * z, x * x + y * y)
        return tuple(mass * v / 12.0 for v in d) + (0.0, 0.0, 0.0)

    def support(self, u_S) -> float:
        return 0.5 * float(np.abs(u_S) @ np.asarray(self.size))

    def contains(self, p_S, shrink=0.0, strict=False):
        return np.all(_less(strict)(np.abs(p_S), 0.5 * np.array(self.size) - shrink), axis=1)

    def sample_surface(self, n, rng):
        # Uniform by area: a face drawn by its area, then a uniform point on it.
        s = self.size
        h = 0.5 * np.array(s)
        areas = np.array([s[1] * s[2], s[0] * s[2], s[0] * s[1]])
        axis = rng.choice(3, size=n, p=areas / areas.sum())
        sign = rng.choice([-1.0, 1.0], size=n)
        p = rng.uniform(-h, h, size=(n, 3))
        p[np.arange(n), axis] = sign * h[axis]
        normal = np.zeros((n, 3))
        normal[np.arange(n), axis] = sign
        return p, normal

    def ray_cast(self, o_S, d_S):
        return _ray_box(o_S, d_S, 0.5 * np.asarray(self.size))

    def drake_shape(self):
        return _drake().Box(*self.size)

    @classmethod
    def random_size(cls, lo, hi, rng):
        return _draw(rng, lo, hi, 3)

    def corner_points(self) -> np.ndarray:
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
        return 0.5 * signs * np.array(self.size)


@_register
@dataclass(frozen=True)
class Cylinder(Geometry):
    """Axis along S's z, centred on S's origin; both ends capped."""

    kind: ClassVar[str] = "cylinder"
    rim_points: ClassVar[int] = 8  # point-contact support points per rim
    radius: float
    length: float

    @property
    def volume(self) -> float:
        return math.pi * self.radius ** 2 * self.length

    @property
    def surface_area(self) -> float:
        return 2.0 * np.pi * self.radius * (self.radius + self.length)

    @property
    def bounding_radius(self) -> float:
        return math.hypot(self.radius, 0.5 * self.length)

    @property
    def half_extents(self) -> np.ndarray:
        return np.array([self.radius, self.radius, 0.5 * self.length])

    @property
    def feature_radius(self) -> float:
        return self.radius

    def inertia(self, mass: float) -> tuple[float, ...]:
        r, h = self.size
        ixx = mass * (3 * r * r + h * h) / 12.0
        return (ixx, ixx, 0.5 * mass * r * r, 0.0, 0.0, 0.0)

    def support(self, u_S) -> float:
        uz = u_S[2]
        return self.radius * math.sqrt(max(0.0, 1.0 - uz ** 2)) + 0.5 * self.length * abs(uz)

    def contains(self, p_S, shrink=0.0, strict=False):
        lt = _less(strict)
        radial = np.linalg.norm(p_S[:, :2], axis=1)
        return lt(radial, self.radius - shrink) & lt(np.abs(p_S[:, 2]),
                                                     0.5 * self.length - shrink)

    def sample_surface(self, n, rng):
        r, length = self.size
        theta = rng.uniform(0.0, 2.0 * np.pi, n)
        side = np.stack([np.cos(theta), np.sin(theta), np.zeros(n)], axis=1)
        on_side = rng.uniform(size=n) < length / (length + r)  # side area / total area
        rho = r * np.sqrt(rng.uniform(size=n))
        cap = rng.choice([-1.0, 1.0], size=n)
        p = np.where(on_side[:, None],
                     r * side + np.outer(rng.uniform(-0.5, 0.5, n) * length, [0, 0, 1]),
                     rho[:, None] * side + np.outer(0.5 * length * cap, [0, 0, 1]))
        normal = np.where(on_side[:, None], side, np.outer(cap, [0, 0, 1]))
        return p, normal

    def ray_cast(self, o_S, d_S):
        return _ray_cylinder(o_S, d_S, self.radius, self.length)

    def drake_shape(self):
        return _drake().Cylinder(self.radius, self.length)

    @classmethod
    def random_size(cls, lo, hi, rng):
        d, length = _draw(rng, lo, hi, 2)
        return (0.5 * d, length)

    def corner_points(self) -> np.ndarray:
        """The two rims, ``rim_points`` evenly spaced points each."""
        angles = np.linspace(0.0, 2 * np.pi, self.rim_points, endpoint=False)
        ring = np.column_stack([np.cos(angles), np.sin(angles)]) * self.radius
        half = 0.5 * self.length
        return np.vstack([np.column_stack([ring, np.full(self.rim_points, z)])
                          for z in (-half, half)])


@_register
@dataclass(frozen=True)
class Sphere(Geometry):
    """Centred on S's origin."""

    kind: ClassVar[str] = "sphere"
    radius: float

    @property
    def volume(self) -> float:
        return 4.0 / 3.0 * math.pi * self.radius ** 3

    @property
    def surface_area(self) -> float:
        return 4.0 * np.pi * self.radius ** 2

    @property
    def bounding_radius(self) -> float:
        return self.radius

    @property
    def half_extents(self) -> np.ndarray:
        return np.full(3, self.radius)

    @property
    def feature_radius(self) -> float:
        return self.radius

    def inertia(self, mass: float) -> tuple[float, ...]:
        i = 0.4 * mass * self.radius ** 2
        return (i, i, i, 0.0, 0.0, 0.0)

    def support(self, u_S) -> float:
        return self.radius

    def contains(self, p_S, shrink=0.0, strict=False):
        return _less(strict)(np.linalg.norm(p_S, axis=1), self.radius - shrink)

    def sample_surface(self, n, rng):
        u = _unit(rng.normal(size=(n, 3)))
        return self.radius * u, u

    def ray_cast(self, o_S, d_S):
        return _ray_sphere(o_S, d_S, self.radius)

    def drake_shape(self):
        return _drake().Sphere(self.radius)

    @classmethod
    def random_size(cls, lo, hi, rng):
        return (0.5 * _draw(rng, lo, hi, 1)[0],)


@_register
@dataclass(frozen=True)
class Capsule(Geometry):
    """A cylinder of ``length`` along S's z with hemispherical ends (total length
    length + 2 radius), centred on S's origin."""

    kind: ClassVar[str] = "capsule"
    radius: float
    length: float

    @property
    def volume(self) -> float:
        r = self.radius
        return math.pi * r ** 2 * self.length + 4.0 / 3.0 * math.pi * r ** 3

    @property
    def surface_area(self) -> float:
        r = self.radius
        return 2.0 * np.pi * r * self.length + 4.0 * np.pi * r ** 2

    @property
    def bounding_radius(self) -> float:
        return self.radius + 0.5 * self.length

    @property
    def half_extents(self) -> np.ndarray:
        return np.array([self.radius, self.radius, 0.5 * self.length + self.radius])

    @property
    def feature_radius(self) -> float:
        return self.radius

    def inertia(self, mass: float) -> tuple[float, ...]:
        # Cylinder plus two hemispheres, masses split by volume.
        r, h = self.size
        v_cyl, v_sph = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
        m_cyl, m_sph = mass * v_cyl / (v_cyl + v_sph), mass * v_sph / (v_cyl + v_sph)
        izz = 0.5 * m_cyl * r * r + 0.4 * m_sph * r * r
        # Hemisphere centroids sit 3r/8 from the flat face; parallel-axis to the middle.
        ixx = (m_cyl * (3 * r * r + h * h) / 12.0
               + m_sph * (0.4 * r * r + h * h / 4 + 3 * h * r / 8))
        return (ixx, ixx, izz, 0.0, 0.0, 0.0)

    def support(self, u_S) -> float:
        return self.radius + 0.5 * self.length * abs(u_S[2])

    def contains(self, p_S, shrink=0.0, strict=False):
        half = 0.5 * self.length
        zc = np.clip(p_S[:, 2], -half, half)
        return _less(strict)(np.linalg.norm(p_S - np.outer(zc, [0, 0, 1]), axis=1),
                             self.radius - shrink)

    def sample_surface(self, n, rng):
        # Uniform by area: the side's share is L / (L + 2r); a uniform sphere point on an
        # end lands on the hemisphere its z sign picks.
        r, length = self.size
        theta = rng.uniform(0.0, 2.0 * np.pi, n)
        side = np.stack([np.cos(theta), np.sin(theta), np.zeros(n)], axis=1)
        on_side = rng.uniform(size=n) < length / (length + 2.0 * r)
        u = _unit(rng.normal(size=(n, 3)))
        end = np.where(u[:, 2] >= 0, 0.5 * length, -0.5 * length)
        p = np.where(on_side[:, None], r * side + np.outer(rng.uniform(-0.5, 0.5, n) * length,
                                                           [0, 0, 1]),
                     r * u + np.outer(end, [0, 0, 1]))
        normal = np.where(on_side[:, None], side, u)
        return p, normal

    def ray_cast(self, o_S, d_S):
        return _ray_capsule(o_S, d_S, self.radius, self.length)

    def drake_shape(self):
        return _drake().Capsule(self.radius, self.length)

    @classmethod
    def random_size(cls, lo, hi, rng):
        # Diameter and length drawn as a cylinder's; the straight part keeps at least lo / 2.
        d, length = _draw(rng, lo, hi, 2)
        return (0.5 * d, max(length - d, lo / 2))


@_register
@dataclass(frozen=True)
class Ellipsoid(Geometry):
    """Semi-axes a, b, c along S's x, y, z, centred on S's origin."""

    kind: ClassVar[str] = "ellipsoid"
    a: float
    b: float
    c: float

    @property
    def volume(self) -> float:
        return 4.0 / 3.0 * math.pi * self.a * self.b * self.c

    @property
    def surface_area(self) -> float:
        """m^2, by Knud Thomsen's approximation (within 1.1%)."""
        a, b, c, p = self.a, self.b, self.c, 1.6075
        return 4.0 * np.pi * (((a * b) ** p + (a * c) ** p + (b * c) ** p) / 3.0) ** (1.0 / p)

    @property
    def bounding_radius(self) -> float:
        return max(self.size)

    @property
    def half_extents(self) -> np.ndarray:
        return np.array(self.size)

    @property
    def feature_radius(self) -> float:
        return min(self.size)

    def inertia(self, mass: float) -> tuple[float, ...]:
        a, b, c = self.size
        return (mass * (b * b + c * c) / 5, mass * (a * a + c * c) / 5, mass * (a * a + b * b) / 5,
                0.0, 0.0, 0.0)

    def support(self, u_S) -> float:
        return float(np.linalg.norm(np.asarray(self.size) * u_S))

    def contains(self, p_S, shrink=0.0, strict=False):
        axes = np.maximum(np.array(self.size) - shrink, 1e-9)
        return _less(strict)(np.sum((p_S / axes) ** 2, axis=1), 1.0)

    def sample_surface(self, n, rng):
        """A uniform sphere sample mapped through the axes (denser near the short axes)."""
        axes = np.array(self.size)
        p = _unit(rng.normal(size=(n, 3))) * axes
        return p, _unit(p / axes**2)

    def ray_cast(self, o_S, d_S):
        return _ray_ellipsoid(o_S, d_S, self.size)

    def drake_shape(self):
        return _drake().Ellipsoid(*self.size)

    @classmethod
    def random_size(cls, lo, hi, rng):
        return tuple(0.5 * d for d in _draw(rng, lo, hi, 3))


# ------------------------------------------------------------------ convex meshes


def read_obj_vertices(path: str | Path) -> np.ndarray:
    """(N, 3) the vertices of a Wavefront OBJ file (its ``v`` lines)."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as e:
        raise ScenarioError(f"convex mesh {str(path)!r} cannot be read: {e.strerror}") from None
    rows = [line.split()[1:4] for line in lines if line.startswith("v ")]
    try:
        vertices = np.array(rows, float).reshape(-1, 3)
    except ValueError:
        raise ScenarioError(f"convex mesh {str(path)!r}: unreadable vertex lines") from None
    if len(vertices) < 4 or not np.all(np.isfinite(vertices)):
        raise ScenarioError(f"convex mesh {str(path)!r}: expected at least 4 finite vertices, "
                            f"got {len(vertices)}")
    return vertices


def outward_triangles(vertices: np.ndarray, triangles: np.ndarray,
                      normals: np.ndarray) -> np.ndarray:
    """(T, 3) ``triangles`` (vertex indices) each wound counter-clockwise seen from
    outside, given each one's outward unit normal (T, 3) (a hull's face equations)."""
    tri = np.array(triangles, copy=True)
    t = np.asarray(vertices)[tri]
    flip = np.einsum("ij,ij->i", np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), normals) < 0
    tri[flip] = tri[flip][:, ::-1]
    return tri


class HullGeometry(Geometry):
    """The convex hull of a point set in S (the hull need not be centred on, or symmetric
    about, S's origin). Subclasses say where the points come from."""

    procedural = False

    def _set_vertices(self, vertices: np.ndarray, label: str) -> None:
        from scipy.spatial import ConvexHull

        self.vertices = np.asarray(vertices, float).reshape(-1, 3)
        try:
            self.hull = ConvexHull(self.vertices)
        except Exception as e:  # scipy's QhullError: flat or degenerate point sets
            raise ScenarioError(f"{label} has no volume: {e}") from None
        # Unit outward normals n and offsets b: inside where n . p + b <= 0.
        self.normals, self.offsets = self.hull.equations[:, :3], self.hull.equations[:, 3]
        self.points = self.vertices[self.hull.vertices]

    def obj_text(self) -> str:
        """The hull as Wavefront OBJ text (its vertices and triangles)."""
        v = "\n".join(f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in self.vertices)
        f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in self._outward_simplices())
        return f"{v}\n{f}\n"

    def _outward_simplices(self) -> np.ndarray:
        """(T, 3) the hull's triangles, each wound counter-clockwise seen from outside."""
        return outward_triangles(self.vertices, self.hull.simplices, self.normals)

    def _in_memory_convex(self, name: str):
        """A Drake Convex built from this hull's OBJ text, with no file on disk."""
        from pydrake.common import MemoryFile

        g = _drake()
        obj = MemoryFile(self.obj_text(), ".obj", f"{name}.obj")
        return g.Convex(g.InMemoryMesh(mesh_file=obj))

    @property
    def volume(self) -> float:
        return float(self.hull.volume)

    @property
    def surface_area(self) -> float:
        return float(self.hull.area)

    @property
    def bounding_radius(self) -> float:
        return float(np.max(np.linalg.norm(self.points, axis=1)))

    @property
    def half_extents(self) -> np.ndarray:
        return np.max(np.abs(self.points), axis=0)

    @property
    def feature_radius(self) -> float:
        extent = np.ptp(self.points, axis=0)
        return float(0.5 * np.min(extent))

    def _tetrahedra(self):
        """Volumes (T,) and centroids (T, 3) of the hull split into tetrahedra at its
        centroid-ish interior point."""
        o = self.points.mean(axis=0)
        tri = self.vertices[self.hull.simplices]  # (T, 3, 3)
        a, b, c = tri[:, 0] - o, tri[:, 1] - o, tri[:, 2] - o
        vol = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0
        return vol, o, tri

    @property
    def centroid(self) -> np.ndarray:
        """(3,) m, the centre of volume in S."""
        vol, o, tri = self._tetrahedra()
        centres = (tri.sum(axis=1) + o) / 4.0
        return (vol[:, None] * centres).sum(axis=0) / vol.sum()

    def inertia(self, mass: float) -> tuple[float, ...]:
        """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a uniform solid about its centre of volume,
        in S (the products are not zero for a general hull)."""
        vol, o, tri = self._tetrahedra()
        density = mass / vol.sum()
        c = self.centroid
        # Each tetrahedron's second moment from its vertices (o, a, b, c) about c.
        verts = np.concatenate([np.broadcast_to(o, (len(tri), 1, 3)), tri], axis=1) - c
        s = verts.sum(axis=1)
        C = (np.einsum("ti,tj->tij", s, s) + np.einsum("tki,tkj->tij", verts, verts)) / 20.0
        C = density * (vol[:, None, None] * C).sum(axis=0)  # covariance-like second moment
        I = np.trace(C) * np.eye(3) - C
        return (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])

    def support(self, u_S) -> float:
        return float(np.max(self.points @ np.asarray(u_S, float)))

    def contains(self, p_S, shrink=0.0, strict=False):
        signed = np.asarray(p_S, float) @ self.normals.T + self.offsets + shrink
        # Face planes from a hull carry rounding: a vertex sits within ~1e-17 m of them.
        return np.all(signed < -1e-12 if strict else signed <= 1e-12, axis=1)

    def sample_surface(self, n, rng):
        tri = self.vertices[self.hull.simplices]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                    axis=1)
        k = rng.choice(len(tri), size=n, p=area / area.sum())
        u, v = rng.uniform(size=(2, n))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        t = tri[k]
        p = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
        return p, self.normals[k]

    def ray_cast(self, o_S, d_S):
        o, d = np.asarray(o_S, float), np.asarray(d_S, float)
        num = -(o @ self.normals.T + self.offsets)  # (R, F): n . (o + t d) + b = 0
        den = d @ self.normals.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        entering, leaving = den < -_EPS, den > _EPS
        t_in = np.max(np.where(entering, t, -np.inf), axis=1)
        t_out = np.min(np.where(leaving, t, np.inf), axis=1)
        parallel_out = np.any((np.abs(den) <= _EPS) & (num < 0), axis=1)
        start_inside = self.contains(o, strict=True)
        hit = (t_in <= t_out) & ~parallel_out & np.isfinite(t_in)
        face = np.argmax(np.where(entering, t, -np.inf), axis=1)
        return _outside_only(t_in, hit, self.normals[face], start_inside)

    def corner_points(self) -> np.ndarray:
        return self.points.copy()


class ConvexGeometry(HullGeometry):
    """The convex hull of a mesh's vertices (an OBJ file), scaled by ``scale``; S is the
    mesh's own frame."""

    kind = "convex"
    uses_mesh = True

    def __init__(self, path: str, scale: float = 1.0):
        self.path, self.scale = str(path), float(scale)
        self._set_vertices(read_obj_vertices(path) * self.scale, f"convex mesh {self.path!r}")

    @classmethod
    def dims(cls) -> tuple[str, ...]:
        return ("scale",)

    @property
    def size(self) -> tuple[float, ...]:
        return (self.scale,)

    def drake_shape(self):
        return _drake().Convex(self.path, self.scale)

    @classmethod
    def random_size(cls, lo, hi, rng):
        raise ScenarioError("convex meshes are imported, not drawn: use binpick objects add")


KINDS[ConvexGeometry.kind] = ConvexGeometry


class MeshSlabGeometry(HullGeometry):
    """Piece ``slab`` of ``slabs``: the convex hull of a visual mesh's vertices in one of
    equal slabs along the mesh's z (``models.mesh_slabs``); S is the mesh's frame."""

    kind = "mesh_slab"
    uses_mesh = True

    def __init__(self, mesh: str, slab: float, slabs: float):
        from binpick.models.mesh_slabs import slab_hull_points

        self.mesh, self.slab, self.slabs = str(mesh), int(slab), int(slabs)
        self._set_vertices(slab_hull_points(self.mesh, self.slab, self.slabs),
                           f"slab {self.slab} of {self.slabs} of {self.mesh!r}")

    @classmethod
    def dims(cls) -> tuple[str, ...]:
        return ("slab", "slabs")

    @property
    def size(self) -> tuple[float, ...]:
        return (float(self.slab), float(self.slabs))

    @classmethod
    def length_dims(cls) -> tuple[int, ...]:
        return ()

    @classmethod
    def check_size(cls, size: tuple[float, ...]) -> None:
        from binpick.models.mesh_slabs import MAX_SLABS

        slab, slabs = size
        if slab != int(slab) or slabs != int(slabs) or not 1 <= slab <= slabs <= MAX_SLABS:
            raise ScenarioError(f"mesh_slab size {size}; expected whole numbers (slab, slabs) "
                                f"with 1 <= slab <= slabs <= {MAX_SLABS}")

    def drake_shape(self):
        return self._in_memory_convex(f"{self.kind}{self.slab}of{self.slabs}")

    @classmethod
    def random_size(cls, lo, hi, rng):
        raise ScenarioError("mesh slabs are cut from an object's visual mesh, not drawn")


KINDS[MeshSlabGeometry.kind] = MeshSlabGeometry

# Parameter grid of a superquadric's hull: fine enough that the hull's volume is within
# 2% of the smooth shape's (1.6% for an ellipsoid, 0.7% at exponent 0.2).
_SQ_ETA, _SQ_OMEGA = 17, 32


class _FamilyHull(HullGeometry):
    """A hull of three semi-axes (a, b, c) m and two more numbers of its own kind, built
    in memory and drawn only by its shape family (``models.families``)."""

    @classmethod
    def length_dims(cls) -> tuple[int, ...]:
        return (0, 1, 2)

    def drake_shape(self):
        return self._in_memory_convex(self.kind)

    @classmethod
    def random_size(cls, lo, hi, rng):
        raise ScenarioError(f"{cls.kind} shapes are drawn by their family (scene.families)")


def _signed_power(x: np.ndarray, e: float) -> np.ndarray:
    # cos(pi/2) is 6e-17, not 0, and a small exponent lifts it to ~1e-4: snap it first,
    # so the hull stays symmetric.
    x = np.where(np.abs(x) < 1e-12, 0.0, x)
    return np.sign(x) * np.abs(x) ** e


class SuperquadricGeometry(_FamilyHull):
    """A superquadric with semi-axes (a, b, c) m and shape exponents e1 (along z) and e2
    (around z): 1 is an ellipsoid, near 0 a box, 2 a double pyramid. Only the convex range
    0 < e <= 2 is a kind: beyond 2 the surface pinches inward. The geometry is the hull of
    a fixed grid of surface points, so it is exactly what Drake simulates and renders."""

    kind = "superquadric"

    def __init__(self, a: float, b: float, c: float, e1: float, e2: float):
        self.check_size((a, b, c, e1, e2))
        self.a, self.b, self.c, self.e1, self.e2 = (float(v) for v in (a, b, c, e1, e2))
        eta = np.linspace(-np.pi / 2, np.pi / 2, _SQ_ETA)[:, None]
        omega = np.linspace(-np.pi, np.pi, _SQ_OMEGA, endpoint=False)[None, :]
        ce, se = _signed_power(np.cos(eta), self.e1), _signed_power(np.sin(eta), self.e1)
        p = np.stack(np.broadcast_arrays(self.a * ce * _signed_power(np.cos(omega), self.e2),
                                         self.b * ce * _signed_power(np.sin(omega), self.e2),
                                         self.c * se + 0.0 * omega), axis=-1).reshape(-1, 3)
        # The poles repeat once per omega; near-duplicate points make qhull's facets slivers.
        self._set_vertices(np.unique(np.round(p, 12), axis=0), "superquadric")

    @classmethod
    def dims(cls) -> tuple[str, ...]:
        return ("a", "b", "c", "e1", "e2")

    @classmethod
    def check_size(cls, size):
        e1, e2 = size[3:]
        if not (0.0 < e1 <= 2.0 and 0.0 < e2 <= 2.0):
            raise ScenarioError(f"superquadric exponents ({e1}, {e2}); expected 0 < e <= 2 "
                                "(the convex range)")

    @property
    def size(self) -> tuple[float, ...]:
        return (self.a, self.b, self.c, self.e1, self.e2)


class PolyhedronGeometry(_FamilyHull):
    """A random convex polyhedron: the hull of ``n`` points drawn uniformly on the surface
    of an ellipsoid with semi-axes (a, b, c) m by a Generator seeded with ``seed``, so the
    five numbers describe the shape exactly. Every point is a vertex (an ellipsoid is
    strictly convex); the centre of volume is near, not at, S's origin."""

    kind = "polyhedron"
    MAX_VERTICES = 64

    def __init__(self, a: float, b: float, c: float, n: float, seed: float):
        self.check_size((a, b, c, n, seed))
        self.a, self.b, self.c = float(a), float(b), float(c)
        self.n, self.seed = int(n), int(seed)
        u = _unit(np.random.default_rng(self.seed).normal(size=(self.n, 3)))
        self._set_vertices(u * np.array([self.a, self.b, self.c]), "polyhedron")

    @classmethod
    def dims(cls) -> tuple[str, ...]:
        return ("a", "b", "c", "n", "seed")

    @property
    def size(self) -> tuple[float, ...]:
        return (self.a, self.b, self.c, float(self.n), float(self.seed))

    @classmethod
    def check_size(cls, size):
        n, seed = size[3:]
        if not (float(n).is_integer() and 4 <= n <= cls.MAX_VERTICES):
            raise ScenarioError(f"polyhedron n={n}; expected a whole number of vertices in "
                                f"[4, {cls.MAX_VERTICES}]")
        if not (float(seed).is_integer() and 0 < seed < 2**53):
            raise ScenarioError(f"polyhedron seed={seed}; expected a whole number > 0")


KINDS[SuperquadricGeometry.kind] = SuperquadricGeometry
KINDS[PolyhedronGeometry.kind] = PolyhedronGeometry


# ------------------------------------------------------------------ posed shapes


@dataclass(frozen=True)
class Shape:
    """One collision primitive, posed in the object frame O.

    kind: a key of KINDS. size: that kind's dimensions (``KINDS[kind].dims()``), m.
    Cylinder and capsule axes are S's z.
    p_OS: m, position of the shape frame S in O. rpy_OS: rad, roll-pitch-yaw of S in O.
    mesh: for kind "convex", the OBJ file whose vertices' hull it is (size: its scale);
        for kind "mesh_slab", the glTF or OBJ (path or package:// URL) it is cut from.
    """

    kind: ShapeKind
    size: tuple[float, ...]
    p_OS: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_OS: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ScenarioError(f"shape kind {self.kind!r}; expected one of {', '.join(KINDS)}")
        dims = KINDS[self.kind].dims()
        if len(self.size) != len(dims):
            raise ScenarioError(
                f"{self.kind} size {self.size}; expected {len(dims)} values ({', '.join(dims)})"
            )
        if not all(math.isfinite(s) and s > 0 for s in self.size):
            raise ScenarioError(f"{self.kind} size {self.size}; expected dimensions > 0 (metres)")
        KINDS[self.kind].check_size(self.size)
        if KINDS[self.kind].uses_mesh != bool(self.mesh):
            raise ScenarioError(f"{self.kind} shape with mesh={self.mesh!r}; convex and "
                                "mesh_slab shapes name their mesh file, and only they have one")

    @cached_property
    def geometry(self) -> Geometry:
        """This kind's Geometry with these dimensions (in S)."""
        if self.mesh:
            return KINDS[self.kind](self.mesh, *self.size)
        return KINDS[self.kind](*self.size)

    # Forwarded to the geometry; see Geometry for each one's contract.
    @property
    def volume(self) -> float:
        """m^3."""
        return self.geometry.volume

    @property
    def surface_area(self) -> float:
        """m^2."""
        return self.geometry.surface_area

    @property
    def bounding_radius(self) -> float:
        """m, radius of a sphere about S's origin that contains the shape."""
        return self.geometry.bounding_radius

    @property
    def half_extents(self) -> np.ndarray:
        """(3,) m, half-sizes of the shape's bounding box in S."""
        return self.geometry.half_extents

    @property
    def bounding_radius_O(self) -> float:
        """m, radius of a sphere about O's origin that contains the shape: exact for hulls
        (a mesh slab lies far from its mesh's origin), |p_OS| plus its own radius otherwise."""
        if not isinstance(self.geometry, HullGeometry):
            return float(np.linalg.norm(self.p_OS)) + self.bounding_radius
        from pydrake.math import RollPitchYaw

        R_OS = RollPitchYaw(self.rpy_OS).ToRotationMatrix().matrix()
        p_O = self.geometry.points @ R_OS.T + np.asarray(self.p_OS)
        return float(np.max(np.linalg.norm(p_O, axis=1)))

    def inertia(self, mass: float) -> tuple[float, ...]:
        """(Ixx, Iyy, Izz, 0, 0, 0) kg m^2 of a uniform solid about its centre, in S."""
        return self.geometry.inertia(mass)

    def support(self, u_S: np.ndarray) -> float:
        """m, the largest p . u over the shape (u_S (3,) unit, in S)."""
        return self.geometry.support(u_S)

    def contains(self, p_S: np.ndarray, shrink: float = 0.0, strict: bool = False) -> np.ndarray:
        """(N,) bool: points p_S (N, 3) inside the shape shrunk by ``shrink`` m."""
        return self.geometry.contains(p_S, shrink, strict)

    def sample_surface(self, n: int, rng: np.random.Generator):
        """(p_S, n_S): ``n`` surface points (n, 3) and outward unit normals, in S."""
        return self.geometry.sample_surface(n, rng)

    def ray_cast(self, o_S: np.ndarray, d_S: np.ndarray):
        """(R,) entry distance (inf for a miss) and (R, 3) outward normals; rays in S."""
        return self.geometry.ray_cast(o_S, d_S)

    def drake_shape(self):
        """The pydrake.geometry Shape."""
        return self.geometry.drake_shape()

    def hydro_resolution(self, chord_tolerance: float) -> float:
        """m, the compliant hydroelastic mesh's resolution hint."""
        return self.geometry.hydro_resolution(chord_tolerance)

    def corner_points(self) -> np.ndarray:
        """(K, 3) point-contact support points in S ((0, 3) for round kinds)."""
        return self.geometry.corner_points()


def solid_inertia(shape: Shape, mass: float) -> tuple[float, ...]:
    """Principal inertia (Ixx, Iyy, Izz, 0, 0, 0) of a uniform solid about its centre, in S."""
    return shape.inertia(mass)
