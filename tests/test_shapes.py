"""Shape kinds against analytic ground truth.

The ground truth here is written independently of binpick.models.shapes:
signed distance functions per kind, Drake's own volumes and inertias,
the divergence theorem, and Monte-Carlo estimates. Every kind in KINDS must
have an entry in SDF, so a new kind is tested as soon as it is registered.
"""

import math
import tempfile

import numpy as np
import pytest
from pydrake.geometry import CalcVolume
from pydrake.multibody.tree import CalcSpatialInertia

from binpick.errors import ScenarioError
from binpick.models.mesh_slabs import SLAB_OVERLAP
from binpick.models.shapes import KINDS, Shape, solid_inertia


def _sdf_box(p, s):
    q = np.abs(p) - 0.5 * np.asarray(s)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _sdf_cylinder(p, s):
    r, length = s
    q = np.column_stack([np.hypot(p[:, 0], p[:, 1]) - r, np.abs(p[:, 2]) - 0.5 * length])
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _sdf_capsule(p, s):
    r, length = s
    axis = np.column_stack([np.zeros((len(p), 2)), np.clip(p[:, 2], -length / 2, length / 2)])
    return np.linalg.norm(p - axis, axis=1) - r


def _level_ellipsoid(p, s):
    # Not a distance, but zero on the surface, negative inside, with the right normal.
    return np.sqrt(np.sum((p / np.asarray(s)) ** 2, axis=1)) - 1.0


# Removed when the test process exits (the files are made at import, for parametrize).
_SCRATCH = tempfile.TemporaryDirectory(prefix="binpick-test-shapes-")


def _convex_file(vertices) -> str:
    """An OBJ file of ``vertices`` (the convex kind reads only its vertices)."""
    with tempfile.NamedTemporaryFile("w", suffix=".obj", dir=_SCRATCH.name,
                                     delete=False) as handle:
        handle.write("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in vertices))
    return handle.name


_HULLS: dict = {}  # path -> face equations


def _level_convex(p, s):
    # max over the hull's face planes: zero on the surface, negative inside (not a
    # distance near edges outside, like the ellipsoid's), from scipy's own hull.
    from scipy.spatial import ConvexHull

    path, scale = s
    if (path, scale) not in _HULLS:
        _HULLS[path, scale] = ConvexHull(np.loadtxt(path, usecols=(1, 2, 3)) * scale).equations
    eq = _HULLS[path, scale]
    return np.max(p @ eq[:, :3].T + eq[:, 3], axis=1)


def _hull_level(points):
    from scipy.spatial import ConvexHull

    eq = ConvexHull(points).equations
    return lambda p: np.max(p @ eq[:, :3].T + eq[:, 3], axis=1)


def _superquadric_points(a, b, c, e1, e2):
    """The superquadric's surface on a (17 x 32) grid of its two angles: the hull kind is
    the convex hull of exactly these points."""
    def f(x, e):  # cos(pi / 2) is exactly 0 here
        x = np.round(x, 12)
        return np.copysign(np.abs(x) ** e, x)

    eta, omega = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 17),
                             np.arange(32) * 2 * np.pi / 32 - np.pi, indexing="ij")
    return np.column_stack([(a * f(np.cos(eta), e1) * f(np.cos(omega), e2)).ravel(),
                            (b * f(np.cos(eta), e1) * f(np.sin(omega), e2)).ravel(),
                            (c * f(np.sin(eta), e1)).ravel()])


def _polyhedron_points(a, b, c, n, seed):
    u = np.random.default_rng(int(seed)).normal(size=(int(n), 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True) * np.array([a, b, c])


_LEVELS: dict = {}


def _level_generated(points_of):
    def level(p, s):
        if s not in _LEVELS:
            _LEVELS[s] = _hull_level(points_of(*s))
        return _LEVELS[s](p)
    return level


_CUBOID = _convex_file([(x, y, z) for x in (-0.03, 0.03) for y in (-0.02, 0.02)
                        for z in (-0.01, 0.01)])
_OCTAHEDRON = _convex_file([(0.03, 0, 0), (-0.03, 0, 0), (0, 0.02, 0), (0, -0.02, 0),
                            (0, 0, 0.04), (0, 0, -0.04)])

# A column of vertices 6 cm tall, in 1 cm layers: its slabs are boxes (the middle one
# of three, like the whole column, centred on S's origin as the generic checks expect).
_COLUMN = _convex_file([(x, y, z) for x in (-0.03, 0.03) for y in (-0.02, 0.02)
                        for z in np.linspace(-0.03, 0.03, 7).tolist()])


def _level_slab(p, s):
    # The hull of the column's layers inside the slab, grown by the overlap (from the
    # vertex list itself, not through the module's reading of it).
    path, slab, slabs = s
    if s not in _LEVELS:
        V = np.loadtxt(path, usecols=(1, 2, 3))
        cuts = np.linspace(V[:, 2].min(), V[:, 2].max(), int(slabs) + 1)
        keep = (V[:, 2] >= cuts[int(slab) - 1] - SLAB_OVERLAP) & \
            (V[:, 2] <= cuts[int(slab)] + SLAB_OVERLAP)
        _LEVELS[s] = _hull_level(V[keep])
    return _LEVELS[s](p)


SDF = {
    "convex": lambda p, s: _level_convex(p, s),
    "mesh_slab": _level_slab,
    "superquadric": _level_generated(_superquadric_points),
    "polyhedron": _level_generated(_polyhedron_points),
    "box": _sdf_box,
    "sphere": lambda p, s: np.linalg.norm(p, axis=1) - s[0],
    "cylinder": _sdf_cylinder,
    "capsule": _sdf_capsule,
    "ellipsoid": _level_ellipsoid,
}

SHAPES = [
    Shape("box", (0.05, 0.03, 0.02)), Shape("box", (0.1, 0.1, 0.1)),
    Shape("sphere", (0.04,)),
    Shape("cylinder", (0.02, 0.1)), Shape("cylinder", (0.05, 0.02)),
    Shape("capsule", (0.02, 0.06)), Shape("capsule", (0.03, 0.01)),
    Shape("ellipsoid", (0.05, 0.03, 0.02)), Shape("ellipsoid", (0.02, 0.02, 0.06)),
    Shape("convex", (1.0,), mesh=_CUBOID), Shape("convex", (1.5,), mesh=_OCTAHEDRON),
    Shape("superquadric", (0.03, 0.04, 0.05, 0.5, 1.5)),
    Shape("superquadric", (0.04, 0.03, 0.02, 1.0, 0.25)),
    Shape("polyhedron", (0.03, 0.04, 0.05, 20.0, 3.0)),
    Shape("mesh_slab", (2.0, 3.0), mesh=_COLUMN), Shape("mesh_slab", (1.0, 1.0), mesh=_COLUMN),
]
# Kinds whose sampler is uniform by area (the ellipsoid's maps a uniform sphere sample).
UNIFORM = ("box", "sphere", "cylinder", "capsule")


def _id(shape):
    # Stable ids (pytest-xdist workers must collect the same names): the mesh's role.
    meshes = {_CUBOID: "cuboid", _OCTAHEDRON: "octahedron", _COLUMN: "column"}
    return f"{shape.kind}{shape.size}" + (f"-{meshes[shape.mesh]}" if shape.mesh else "")


def _f(shape, p, chunk=20_000):
    """The ground truth's level at each point of p, in chunks: a hull's level is a
    (points x faces) product, about 10 GB for the 1.2 M ray samples below at once
    (two test workers at once, beside a benchmark, ran the machine out of memory)."""
    size = (shape.mesh, *shape.size) if shape.mesh else shape.size
    p = np.atleast_2d(p)
    return np.concatenate([SDF[shape.kind](p[i:i + chunk], size)
                           for i in range(0, max(len(p), 1), chunk)])


def _normal(shape, p, h=1e-7):
    """Outward unit normals from the ground truth's numerical gradient."""
    g = np.column_stack([(_f(shape, p + h * e) - _f(shape, p - h * e)) / (2 * h)
                         for e in np.eye(3)])
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def _units(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def test_every_kind_has_ground_truth():
    assert set(KINDS) == set(SDF)
    assert {s.kind for s in SHAPES} == set(KINDS)


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_sampled_points_lie_on_the_surface_with_outward_normals(shape):
    p, n = shape.sample_surface(3000, np.random.default_rng(0))
    assert p.shape == n.shape == (3000, 3)
    np.testing.assert_allclose(_f(shape, p), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    # Away from edges (where the gradient is undefined) the normal is the gradient's.
    smooth = np.linalg.norm(_normal(shape, p, 1e-5) - _normal(shape, p, 1e-7), axis=1) < 1e-6
    assert smooth.mean() > 0.95
    np.testing.assert_allclose(n[smooth], _normal(shape, p[smooth]), atol=1e-5)


@pytest.mark.parametrize("shape", [s for s in SHAPES if s.kind in UNIFORM], ids=_id)
def test_uniform_sampling_obeys_the_divergence_theorem(shape):
    """For uniform-by-area points, mean(p . n) = 3 V / A and mean(x_i^2 p . n) = 5 int x_i^2 dV / A:
    a check of the sampler's density, its normals, the area and the volume at once."""
    p, n = shape.sample_surface(200_000, np.random.default_rng(1))
    pn = np.einsum("ij,ij->i", p, n)
    assert pn.mean() == pytest.approx(3 * shape.volume / shape.surface_area, rel=0.01)
    # Second moments from the inertia of a unit-density solid: I_xx = int (y^2 + z^2) dV.
    Ixx, Iyy, Izz, *_ = shape.inertia(shape.volume)
    second = 0.5 * np.array([Iyy + Izz - Ixx, Ixx + Izz - Iyy, Ixx + Iyy - Izz])
    np.testing.assert_allclose((p**2 * pn[:, None]).mean(axis=0) * shape.surface_area / 5,
                               second, rtol=0.03)


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_volume_and_inertia_match_drake(shape):
    assert shape.volume == pytest.approx(CalcVolume(shape.drake_shape()), rel=1e-12)
    M = CalcSpatialInertia(shape.drake_shape(), 700.0)  # about S's origin, in S
    p_SCm = M.get_com()
    I = M.Shift(p_SCm).CalcRotationalInertia().CopyToFullMatrix3()  # about the centroid
    xx, yy, zz, xy, xz, yz = solid_inertia(shape, M.get_mass())
    ours = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    np.testing.assert_allclose(ours, I, rtol=1e-9, atol=1e-9 * np.abs(I).max())
    if shape.kind in ("polyhedron", "mesh_slab"):  # the kinds not centred on S's origin
        np.testing.assert_allclose(shape.geometry.centroid, p_SCm, atol=1e-12)
    else:
        np.testing.assert_allclose(p_SCm, 0.0, atol=1e-12)
        np.testing.assert_allclose(ours - np.diag(np.diag(ours)), 0.0,
                                   atol=1e-12 * np.abs(I).max())


@pytest.mark.parametrize("e1, e2", [(1.0, 1.0), (0.2, 0.2), (0.5, 1.5), (2.0, 2.0),
                                    (1.7, 0.4)])
def test_superquadric_hull_is_within_two_percent_of_the_smooth_volume(e1, e2):
    from scipy.special import beta

    a, b, c = 0.03, 0.04, 0.05
    smooth = 2 * a * b * c * e1 * e2 * beta(e1 / 2 + 1, e1) * beta(e2 / 2, e2 / 2)
    hull = Shape("superquadric", (a, b, c, e1, e2)).volume
    assert 0.98 * smooth <= hull <= smooth * (1 + 1e-9)  # inscribed: never larger


def test_hull_kinds_refuse_parameters_outside_their_range_when_made():
    with pytest.raises(ScenarioError, match="convex range"):
        Shape("superquadric", (0.03, 0.03, 0.03, 2.5, 1.0))
    with pytest.raises(ScenarioError, match="whole number of vertices"):
        Shape("polyhedron", (0.03, 0.03, 0.03, 3.5, 1.0))
    with pytest.raises(ScenarioError, match="whole number > 0"):
        Shape("polyhedron", (0.03, 0.03, 0.03, 12.0, 0.5))


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_volume_and_inside_test_agree_with_monte_carlo(shape):
    rng = np.random.default_rng(2)
    h = 1.25 * shape.half_extents  # a margin, so the bounding box is checked too
    p = rng.uniform(-h, h, (200_000, 3))
    inside = shape.contains(p)
    np.testing.assert_array_equal(inside, _f(shape, p) <= 0)
    frac = inside.mean()
    sigma = math.sqrt(frac * (1 - frac) / len(p))
    assert abs(frac * np.prod(2 * h) - shape.volume) < 4 * sigma * np.prod(2 * h)


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_extents_support_and_bounding_radius_are_tight(shape):
    rng = np.random.default_rng(3)
    p, _ = shape.sample_surface(20_000, rng)
    h = shape.half_extents
    assert np.all(np.abs(p) <= h + 1e-12)
    for i, e in enumerate(np.eye(3)):  # h is centred on S's origin: the farther side
        assert max(shape.support(e), shape.support(-e)) == pytest.approx(h[i], rel=1e-12)
    u = np.vstack([_units(rng, 200), np.eye(3), -np.eye(3)])
    support = np.array([shape.support(v) for v in u])
    reach = (p @ u.T).max(axis=0)  # the samples' own support
    assert np.all(reach <= support + 1e-12)
    np.testing.assert_allclose(reach, support, rtol=0.02)
    r = shape.bounding_radius
    assert np.linalg.norm(p, axis=1).max() <= r + 1e-12
    dense = np.array([shape.support(v) for v in _units(rng, 20_000)])
    assert dense.max() <= r + 1e-12 and dense.max() == pytest.approx(r, rel=2e-3)


def test_ellipsoid_area_is_within_thomsens_bound_of_exact_spheroids():
    a, c = 0.02, 0.06  # prolate: S = 2 pi a^2 (1 + c / (a e) asin e)
    e = math.sqrt(1 - a * a / (c * c))
    prolate = 2 * math.pi * a * a * (1 + c / (a * e) * math.asin(e))
    assert Shape("ellipsoid", (a, a, c)).surface_area == pytest.approx(prolate, rel=0.011)
    a, c = 0.06, 0.02  # oblate: S = 2 pi a^2 (1 + (1 - e^2) / e atanh e)
    e = math.sqrt(1 - c * c / (a * a))
    oblate = 2 * math.pi * a * a * (1 + (1 - e * e) / e * math.atanh(e))
    assert Shape("ellipsoid", (a, a, c)).surface_area == pytest.approx(oblate, rel=0.011)
    assert Shape("ellipsoid", (0.03,) * 3).surface_area == pytest.approx(
        Shape("sphere", (0.03,)).surface_area, rel=1e-12)


def test_sphere_bounding_radius_is_its_radius():
    assert Shape("sphere", (0.037,)).bounding_radius == 0.037
    assert Shape("sphere", (0.037,)).support(np.array([0.6, 0.0, 0.8])) == 0.037


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_rays_aimed_along_inward_normals_enter_at_the_aim_point(shape):
    # Every kind is convex: a ray from outside along -n toward a surface point p first
    # enters exactly at p, through the face whose normal is n.
    p, n = shape.sample_surface(2000, np.random.default_rng(4))
    t, n_hit = shape.ray_cast(p + 0.3 * n, -n)
    np.testing.assert_allclose(t, 0.3, atol=1e-9)
    smooth = np.linalg.norm(_normal(shape, p, 1e-5) - _normal(shape, p, 1e-7), axis=1) < 1e-6
    np.testing.assert_allclose(n_hit[smooth], n[smooth], atol=1e-7)


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_random_rays_hit_the_surface_first_and_misses_never_enter(shape):
    rng = np.random.default_rng(5)
    R = 4 * shape.bounding_radius
    o = R * _units(rng, 3000)
    target = rng.uniform(-1, 1, (3000, 3)) * shape.half_extents * 1.3
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:50] = np.eye(3)[rng.integers(3, size=50)] * rng.choice([-1, 1], (50, 1))  # axis-parallel
    t, n = shape.ray_cast(o, d)
    hit = np.isfinite(t)
    assert 0.2 < hit.mean() < 0.95
    q = o[hit] + t[hit, None] * d[hit]
    np.testing.assert_allclose(_f(shape, q), 0.0, atol=1e-12)
    smooth = np.linalg.norm(_normal(shape, q, 1e-5) - _normal(shape, q, 1e-7), axis=1) < 1e-6
    np.testing.assert_allclose(n[hit][smooth], _normal(shape, q[smooth]), atol=1e-6)
    # Nothing of the shape lies on a ray before its hit, nor anywhere along a miss.
    s = np.linspace(0.0, 1.0, 400)
    span = np.where(hit, t, 2 * R)
    along = o[:, None] + (s[None, :, None] * span[:, None, None] - 1e-9) * d[:, None]
    depth = _f(shape, along.reshape(-1, 3)).reshape(len(o), -1)
    assert depth.min() > -1e-9


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_rays_starting_inside_report_no_entry(shape):
    p, n = shape.sample_surface(200, np.random.default_rng(6))
    t, _ = shape.ray_cast(0.5 * p, n)
    assert np.all(np.isinf(t))


@pytest.mark.parametrize("shape", SHAPES, ids=_id)
def test_inside_test_strictness_and_shrink(shape):
    p, n = shape.sample_surface(2000, np.random.default_rng(7))
    eps = 1e-4
    assert shape.contains(p - eps * n).all() and not shape.contains(p + eps * n).any()
    assert not shape.contains(p + eps * n, strict=True).any()
    if shape.kind != "ellipsoid":  # shrinking an ellipsoid's axes is not an offset surface
        assert not shape.contains(p - 0.5 * eps * n, shrink=eps).any()
    corners = shape.corner_points()
    if len(corners):
        assert shape.contains(corners).all() and not shape.contains(corners, strict=True).any()


def test_corner_points_are_box_vertices_and_cylinder_rims():
    box = Shape("box", (0.05, 0.03, 0.02))
    c = box.corner_points()
    assert {tuple(v) for v in c} == {(x, y, z) for x in (-0.025, 0.025) for y in (-0.015, 0.015)
                                     for z in (-0.01, 0.01)}
    cyl = Shape("cylinder", (0.02, 0.1))
    c = cyl.corner_points()
    np.testing.assert_allclose(np.hypot(c[:, 0], c[:, 1]), 0.02)
    np.testing.assert_allclose(np.abs(c[:, 2]), 0.05)
    assert (c[:, 2] > 0).sum() == (c[:, 2] < 0).sum() >= 3  # a support polygon on each end
    for kind, size in (("sphere", (0.03,)), ("capsule", (0.02, 0.05)),
                       ("ellipsoid", (0.03, 0.02, 0.01))):
        assert Shape(kind, size).corner_points().shape == (0, 3)


@pytest.mark.parametrize("shape", [s for s in SHAPES if s.kind in ("sphere", "cylinder",
                                                                    "capsule")], ids=_id)
def test_hydro_resolution_keeps_the_chord_error_within_tolerance(shape):
    tol = 5e-4
    edge = shape.hydro_resolution(tol)
    r = shape.size[0]  # the tightest round radius of these kinds
    sagitta = r - math.sqrt(r * r - (edge / 2) ** 2)  # an edge's chord error on radius r
    assert 0.8 * tol < sagitta <= tol * 1.2  # ~tol: not needlessly fine either


def test_bad_shapes_are_refused_with_their_values():
    with pytest.raises(ScenarioError, match=r"'cone'.*box, cylinder"):
        Shape("cone", (0.1, 0.2))
    with pytest.raises(ScenarioError, match=r"cylinder size \(0.1,\); expected 2 values "
                                            r"\(radius, length\)"):
        Shape("cylinder", (0.1,))
    for bad in ((0.1, -0.1, 0.1), (0.1, float("nan"), 0.1), (0.0, 0.1, 0.1)):
        with pytest.raises(ScenarioError, match="dimensions > 0"):
            Shape("box", bad)


def test_geometry_is_not_part_of_the_record():
    a = Shape("capsule", (0.02, 0.06), (0.0, 0.01, 0.0))
    _ = a.geometry  # cached on the instance
    b = Shape("capsule", (0.02, 0.06), (0.0, 0.01, 0.0))
    assert a == b and hash(a) == hash(b)
    from binpick.loader import from_dict, to_dict

    data = to_dict(a)
    assert set(data) == {"kind", "size", "p_OS", "rpy_OS", "mesh"}
    assert from_dict(Shape, data) == a
