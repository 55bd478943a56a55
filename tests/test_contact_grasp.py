"""Model-based grasp analysis and analytic antipodal pairs."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from binpick.contact.antipodal_analytic import (
    cloud_antipodal_pairs,
    ellipse,
    find_antipodal_pairs,
    gear,
    sample_boundary,
    superellipsoid,
)
from binpick.contact.model_grasp import (
    ContactStatus,
    FingerModel,
    analyze_grasp,
)
from binpick.contact.raycast import first_hit
from binpick.errors import ScenarioError
from binpick.models.objects import ObjectSpec, Shape, solid_inertia


def _obj(kind, size, rpy=(0.0, 0.0, 0.0)):
    shape = Shape(kind, size, rpy_OS=rpy)
    return ObjectSpec(kind, 0.2, solid_inertia(shape, 0.2), (shape,))


def _pose(yaw=0.0, p=(0.0, 0.0, 0.0)):
    X = np.eye(4)
    X[:3, :3] = RotationMatrix.MakeZRotation(yaw).matrix()
    X[:3, 3] = p
    return X


def test_raycast_hits_match_analytic_surfaces():
    o = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.3, 0.0]])
    d = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
    t, p, n = first_hit(_obj("sphere", (0.05,)), np.eye(4), o, d)
    np.testing.assert_allclose(p[:2], [[0.05, 0, 0], [0, 0, 0.05]], atol=1e-12)
    np.testing.assert_allclose(n[:2], [[1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert np.isinf(t[2]) and np.all(np.isnan(p[2]))
    t, p, n = first_hit(_obj("cylinder", (0.03, 0.1)), np.eye(4), o, d)  # axis along z
    np.testing.assert_allclose(p[:2], [[0.03, 0, 0], [0, 0, 0.05]], atol=1e-12)
    np.testing.assert_allclose(n[1], [0, 0, 1])


def test_box_grasp_is_antipodal_and_in_force_closure():
    box = _obj("box", (0.06, 0.04, 0.1))
    a = analyze_grasp(_pose(), box, _pose(p=(0.0, 0.0, 0.0)))
    assert a.status == ContactStatus.OK and a.antipodal and a.force_closure and a.epsilon > 0
    np.testing.assert_allclose(a.p_WC, [[0.03, 0, 0], [-0.03, 0, 0]], atol=1e-12)
    assert np.isclose(a.width, 0.06)
    # The gravity-holding forces balance the weight exactly.
    assert a.gravity.feasible and np.isclose(a.gravity.forces[:, 2].sum(), 0.2 * 9.81)


def test_heuristic_and_model_agree_on_tilted_grasps():
    box = _obj("box", (0.06, 0.04, 0.1))
    mild = analyze_grasp(_pose(yaw=0.2), box, np.eye(4), FingerModel(mu=0.5))
    assert mild.antipodal and mild.force_closure
    steep = analyze_grasp(_pose(yaw=0.6), box, np.eye(4), FingerModel(mu=0.5))
    assert not steep.antipodal and not steep.force_closure


def test_point_fingers_never_close_but_soft_fingers_do_on_a_cylinder():
    can = _obj("cylinder", (0.03, 0.1))
    assert not analyze_grasp(_pose(), can, np.eye(4), FingerModel(torsion=0.0)).force_closure
    assert analyze_grasp(_pose(), can, np.eye(4), FingerModel(torsion=0.005)).force_closure


def test_miss_and_too_wide_are_statuses():
    sphere = _obj("sphere", (0.05,))
    assert analyze_grasp(_pose(p=(0.0, 0.5, 0.0)), sphere, np.eye(4)).status == ContactStatus.MISS
    big = analyze_grasp(_pose(), sphere, np.eye(4), FingerModel(max_separation=0.05))
    assert big.status == ContactStatus.TOO_WIDE
    with pytest.raises(ScenarioError, match="mu"):
        FingerModel(mu=-1.0)
    with pytest.raises(ScenarioError, match="X_WG"):
        analyze_grasp(np.eye(3), sphere, np.eye(4))


def test_ellipse_antipodal_pairs_lie_along_its_axes():
    a, b = 0.06, 0.03
    res = find_antipodal_pairs(ellipse(a, b), starts=36)
    assert len(res.pairs) == 2
    major, minor = res.pairs
    assert np.isclose(major.width, 2 * a) and major.kind == "maximum"
    assert np.isclose(minor.width, 2 * b) and minor.kind == "saddle"
    np.testing.assert_allclose(np.abs(major.p1), [a, 0], atol=1e-7)
    np.testing.assert_allclose(np.abs(minor.p1), [0, b], atol=1e-7)
    # Closed-form Hessian eigenvalues at the minor-axis pair: 2a^2 - 2b^2 and -2b^2.
    np.testing.assert_allclose(sorted(minor.eigenvalues), [-2 * b * b, 2 * a * a - 2 * b * b],
                               atol=1e-9)


def test_gear_widest_pair_is_tip_to_tip_and_cloud_pairs_are_no_wider():
    shape = gear(0.05, 0.1, 4)
    res = find_antipodal_pairs(shape, starts=36)
    widest = res.pairs[0]
    assert widest.kind == "maximum" and np.isclose(widest.width, 2 * 0.05 * 1.1)
    assert np.isclose(np.linalg.norm(widest.p1), 0.055)  # a tooth tip
    xyz, normals = sample_boundary(shape, 400, np.random.default_rng(0))
    pairs = cloud_antipodal_pairs(xyz, normals, mu=0.1)
    assert len(pairs) > 0
    widths = np.linalg.norm(xyz[pairs[:, 0]] - xyz[pairs[:, 1]], axis=1)
    assert widths.max() <= max(p.width for p in res.pairs) + 1e-3


def test_ellipsoid_superellipsoid_pairs_lie_along_its_three_axes():
    a, b, c = 0.05, 0.035, 0.025
    res = find_antipodal_pairs(superellipsoid(a, b, c, 1), starts=12)  # n = 1: an ellipsoid
    assert [p.kind for p in res.pairs] == ["maximum", "saddle", "saddle"]
    np.testing.assert_allclose([p.width for p in res.pairs], [2 * a, 2 * b, 2 * c], atol=1e-7)
    for axis, (pair, half) in enumerate(zip(res.pairs, (a, b, c))):
        expected = np.zeros(3)
        expected[axis] = half
        np.testing.assert_allclose(np.abs(pair.p1), expected, atol=1e-7)
        np.testing.assert_allclose(pair.p1, -pair.p2, atol=1e-7)


def test_boxy_superellipsoid_diameter_is_its_farthest_boundary_point_pair():
    shape = superellipsoid(0.05, 0.035, 0.025, 2)
    res = find_antipodal_pairs(shape, starts=12)
    widest = res.pairs[0]
    assert widest.kind == "maximum" and widest.width > 2 * 0.05 + 1e-3  # a diagonal, not an axis
    xyz, _ = sample_boundary(shape, 4000, np.random.default_rng(1))
    assert np.isclose(widest.width, 2 * np.linalg.norm(xyz, axis=1).max(), atol=1e-3)
    with pytest.raises(ScenarioError, match="n="):
        superellipsoid(0.05, 0.035, 0.025, 0)


def test_raycast_enters_a_union_of_posed_shapes_at_its_first_surface():
    # The mustard bottle: three convex slabs of its scan, posed at the visual's offset.
    from binpick.models.objects import make_object
    from test_shapes import SDF

    spec = make_object("006_mustard_bottle", None)
    rng = np.random.default_rng(0)
    X_WO = np.eye(4)
    X_WO[:3, :3] = RotationMatrix.MakeXRotation(0.3).matrix() @ RotationMatrix.MakeZRotation(
        1.1).matrix()
    X_WO[:3, 3] = (0.1, -0.2, 0.3)
    u = rng.normal(size=(3000, 3))
    o = X_WO[:3, 3] + 2 * spec.bounding_radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    d = X_WO[:3, 3] + rng.uniform(-0.08, 0.08, (3000, 3)) - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)

    def union_sdf(p_W):
        out = []
        for s in spec.collision:
            R = RollPitchYaw(*s.rpy_OS).ToRotationMatrix().matrix()
            X_WS = X_WO @ np.block([[R, np.array(s.p_OS)[:, None]], [np.zeros((1, 3)), 1.0]])
            p_S = (p_W - X_WS[:3, 3]) @ X_WS[:3, :3]
            if s.kind == "mesh_slab":  # its hull's own planes (test_shapes checks the hull)
                g = s.geometry
                out.append(np.max(p_S @ g.normals.T + g.offsets, axis=1))
            else:
                out.append(SDF[s.kind](p_S, s.size))
        return np.min(out, axis=0)

    t, p, n = first_hit(spec, X_WO, o, d)
    hit = np.isfinite(t)
    assert 0.2 < hit.mean() < 0.9
    np.testing.assert_allclose(union_sdf(p[hit]), 0.0, atol=1e-12)
    # The outward normal points out of the union: a step along it leaves, one against enters.
    assert np.all(union_sdf(p[hit] + 1e-5 * n[hit]) > 0)
    assert np.mean(union_sdf(p[hit] - 1e-5 * n[hit]) < 0) > 0.99  # all but grazing edges
    s = np.linspace(0.0, 1.0, 300)
    span = np.where(hit, t, 4 * spec.bounding_radius)
    along = o[:, None] + (s[None, :, None] * span[:, None, None] - 1e-9) * d[:, None]
    assert union_sdf(along.reshape(-1, 3)).min() > -1e-9  # nothing before the entry
