"""Procedural shape families: seeded objects in parameter ranges.

Three are compound and concave, built from boxes, which is what makes them hard
for antipodal grasps:
- ``l_box``: a flat L, two legs at a right angle;
- ``t_box``: a flat T, a stem from the middle of a bar;
- ``ring``: a flat ring of ``RING_SEGMENTS`` boxes around a hole.
Two are convex, with no flat faces to rest on or grasp across:
- ``superquadric``: from box-like through ellipsoid to double pyramid (exponents
  in (0, 2], the convex range);
- ``polyhedron``: the hull of random points on an ellipsoid, a random rock.
Each object draws its parameters uniformly from ``FamilySizes`` (one range per
parameter), so the same seed gives the same object, and a benchmark can tune on
one range and test on another. The boxes never overlap (a ring's segments meet
at their inner corners), so the mass follows the density exactly and the
inertia is summed over the boxes about the common centre of mass, which is the
object frame's origin; a convex object's one hull is posed so that its centre
of volume is that origin.
"""

from __future__ import annotations

import numpy as np

from binpick.models.shapes import Shape
from binpick.spec import FamilySizes

BOX_FAMILIES = ("l_box", "t_box", "ring")
HULL_FAMILIES = ("superquadric", "polyhedron")
FAMILIES = BOX_FAMILIES + HULL_FAMILIES
RING_SEGMENTS = 8


def family_boxes(name: str, sizes: FamilySizes, rng: np.random.Generator
                 ) -> tuple[list[tuple[np.ndarray, np.ndarray, float]], dict[str, float]]:
    """([(size (3,), centre (3,), yaw)], parameters): the boxes of one ``name`` object in
    a frame at the plate's corner or the ring's centre, and what was drawn."""
    def draw(rng_range):
        return float(rng.uniform(*rng_range))

    h = draw(sizes.height)
    if name in ("l_box", "t_box"):
        a, b, w = draw(sizes.arm), draw(sizes.arm), draw(sizes.width)
        if name == "l_box":  # leg a along x from the corner, leg b along y beside it
            boxes = [(np.array([a, w, h]), np.array([a / 2, w / 2, 0.0]), 0.0),
                     (np.array([w, b, h]), np.array([w / 2, w + b / 2, 0.0]), 0.0)]
        else:  # bar a along x, stem b along y from the bar's middle
            boxes = [(np.array([a, w, h]), np.array([0.0, w / 2, 0.0]), 0.0),
                     (np.array([w, b, h]), np.array([0.0, w + b / 2, 0.0]), 0.0)]
        return boxes, {"arm_a": a, "arm_b": b, "width": w, "height": h}
    if name == "ring":
        w = draw(sizes.width)
        r = max(draw(sizes.ring_radius), 0.5 * w + 1e-3)  # the hole stays open
        inner = r - w / 2
        # Each segment's inner face spans its sector's inner chord: neighbours meet there.
        length = 2 * inner * np.tan(np.pi / RING_SEGMENTS)
        boxes = []
        for k in range(RING_SEGMENTS):
            yaw = 2 * np.pi * k / RING_SEGMENTS
            c = (inner + w / 2) * np.array([np.cos(yaw), np.sin(yaw), 0.0])
            boxes.append((np.array([w, length, h]), c, yaw))
        return boxes, {"radius": r, "width": w, "height": h}
    raise ValueError(f"unknown family {name!r}; expected one of {', '.join(FAMILIES)}")


def hull_shape(name: str, sizes: FamilySizes, rng: np.random.Generator
               ) -> tuple[Shape, dict[str, float]]:
    """(the shape in its own frame, parameters) of one ``superquadric`` or ``polyhedron``:
    three semi-axes from half of ``sizes.extent`` each."""
    a, b, c = (0.5 * float(v) for v in rng.uniform(*sizes.extent, 3))
    params = {"a": a, "b": b, "c": c}
    if name == "superquadric":
        e1, e2 = (float(v) for v in rng.uniform(*sizes.exponent, 2))
        return Shape(name, (a, b, c, e1, e2)), {**params, "e1": e1, "e2": e2}
    if name == "polyhedron":
        lo, hi = sizes.vertices
        n = int(rng.integers(lo, hi + 1))
        seed = int(rng.integers(1, 2**53))
        return Shape(name, (a, b, c, float(n), float(seed))), {**params, "vertices": n}
    raise ValueError(f"unknown family {name!r}; expected one of {', '.join(HULL_FAMILIES)}")


def family_shapes(name: str, sizes: FamilySizes, rng: np.random.Generator
                  ) -> tuple[tuple[Shape, ...], float, tuple[float, ...], dict[str, float]]:
    """(shapes posed about the centre of mass, mass kg, inertia about it (6,), parameters)
    of one object of family ``name``."""
    if name in HULL_FAMILIES:
        shape, params = hull_shape(name, sizes, rng)
        mass = sizes.density * shape.volume
        centre = shape.geometry.centroid
        posed = Shape(shape.kind, shape.size, tuple(float(v) for v in -centre))
        return (posed,), float(mass), tuple(float(v) for v in shape.inertia(mass)), params
    boxes, params = family_boxes(name, sizes, rng)
    size = np.array([b[0] for b in boxes])
    centre = np.array([b[1] for b in boxes])
    yaw = np.array([b[2] for b in boxes])
    m = sizes.density * np.prod(size, axis=1)
    com = (m[:, None] * centre).sum(axis=0) / m.sum()
    d = centre - com
    # Each box's own principal inertia, turned by its yaw, plus the parallel-axis term.
    own = np.array([Shape("box", tuple(sz)).inertia(mk)[:3] for sz, mk in zip(size, m)])
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((len(boxes), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    I = np.einsum("kij,kj,klj->il", R, own, R)
    I += np.einsum("k,kij->ij", m, np.einsum("k,ij->kij", np.einsum("ki,ki->k", d, d),
                                                np.eye(3)) - np.einsum("ki,kj->kij", d, d))
    shapes = tuple(Shape("box", tuple(float(v) for v in sz), tuple(float(v) for v in p),
                         (0.0, 0.0, float(a))) for sz, p, a in zip(size, d, yaw))
    inertia = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    return shapes, float(m.sum()), tuple(float(v) for v in inertia), params
