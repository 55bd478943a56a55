"""Spatial forces, cones, force closure, epsilon and equilibrium against known answers."""

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from binpick.contact import spatial
from binpick.contact.closure import ferrari_canny, force_closure, resist_wrench
from binpick.contact.cones import (
    ContactSet,
    contact_wrench_generators,
    friction_cone_edges,
    in_friction_cone,
    minkowski_sum,
)
from binpick.contact.equilibrium import (
    Bodies,
    Contacts,
    box_on_ramp,
    least_friction,
    solve_equilibrium,
    three_sphere_stack,
    tilted_brick,
)
from binpick.contact.results import SolveStatus
from binpick.errors import ScenarioError

ANTIPODAL = dict(p_FC=[[0.05, 0, 0], [-0.05, 0, 0]], n_F=[[-1.0, 0, 0], [1.0, 0, 0]])
TETRA = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)


def test_shift_and_reexpress_match_hand_computation():
    F_Bp_E = np.array([1.0, 0.0, 0.0, 0.0, 2.0, 0.0])  # tau (1,0,0), f (0,2,0)
    p_BpBq = np.array([0.0, 0.0, 3.0])
    # tau_Bq = tau_Bp - p_BpBq x f = (1,0,0) - (0,0,3)x(0,2,0) = (1,0,0) - (-6,0,0) = (7,0,0)
    np.testing.assert_allclose(spatial.shift(F_Bp_E, p_BpBq), [7, 0, 0, 0, 2, 0])
    drake = spatial.to_drake(F_Bp_E).Shift(p_BpBq)
    np.testing.assert_allclose(spatial.from_drake(drake), [7, 0, 0, 0, 2, 0])
    R = RotationMatrix.MakeZRotation(np.pi / 2).matrix()
    np.testing.assert_allclose(spatial.reexpress(F_Bp_E, R), [0, 1, 0, -2, 0, 0], atol=1e-12)
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, [0.0, 0.0, -3.0]
    # Re-express in A, then shift to A's origin, which sits 3 m above E's along z.
    np.testing.assert_allclose(spatial.transform(F_Bp_E, X),
                               spatial.shift(spatial.reexpress(F_Bp_E, R), [0, 0, 3.0]))


def test_gravity_wrench_at_com_is_pure_force_and_gains_torque_off_it():
    np.testing.assert_allclose(spatial.gravity_wrench(2.0), [0, 0, 0, 0, 0, -19.62])
    w = spatial.gravity_wrench(2.0, p_PCm_E=[0.1, 0, 0])
    np.testing.assert_allclose(w[:3], [0, 1.962, 0])  # (0.1,0,0) x (0,0,-19.62)


def test_friction_cone_edges_lie_on_the_exact_cone_and_circumscribed_contains_it():
    n = np.array([[0.0, 0.0, 1.0]])
    d = friction_cone_edges(n, 0.5, 6)[0]
    assert np.allclose(np.linalg.norm(d[:, :2], axis=1), 0.5)
    assert np.all(in_friction_cone(d, np.tile(n, (6, 1)), 0.5))
    d_out = friction_cone_edges(n, 0.5, 6, circumscribed=True)[0]
    mid = 0.5 * (d_out[0] + d_out[1])  # edge midpoints touch the exact cone
    assert np.isclose(np.linalg.norm(mid[:2]), 0.5 * mid[2])


def test_minkowski_sum_stacks_generators_in_a_common_frame():
    a = ContactSet([[0.0, 0, -0.05]], [[0, 0, 1.0]], 0.5)
    b = ContactSet([[0.0, 0, 0.05]], [[0, 0, -1.0]], 0.5)
    both = ContactSet([[0.0, 0, -0.05], [0.0, 0, 0.05]], [[0, 0, 1.0], [0, 0, -1.0]], 0.5)
    W = minkowski_sum(contact_wrench_generators(a, 8), contact_wrench_generators(b, 8))
    np.testing.assert_allclose(W, contact_wrench_generators(both, 8))
    assert np.linalg.matrix_rank(contact_wrench_generators(a, 8, a.p_FC[0])[:, :3]) == 0
    assert np.linalg.matrix_rank(contact_wrench_generators(a, 8)[:, :3]) == 2


def test_antipodal_point_contacts_cannot_resist_axial_torque_but_soft_fingers_can():
    point = ContactSet(**ANTIPODAL, mu=0.5)
    soft = ContactSet(**ANTIPODAL, mu=0.5, torsion=0.01)
    torque_about_axis = [0.01, 0, 0, 0, 0, 0]
    assert resist_wrench(point, torque_about_axis).status is SolveStatus.INFEASIBLE
    r = resist_wrench(soft, torque_about_axis)
    assert r.feasible
    moment = (r.torsion[:, None] * soft.n_F).sum(axis=0)  # torsion about each normal
    np.testing.assert_allclose(moment, [-0.01, 0, 0], atol=1e-6)  # cancels the applied torque
    assert not force_closure(point).force_closure
    assert force_closure(soft).force_closure


@pytest.mark.parametrize("backend", ["drake", "scipy"])
def test_well_placed_contacts_give_force_closure(backend):
    tetra = ContactSet(0.05 * TETRA, -TETRA, 0.5)
    assert force_closure(tetra, backend=backend).force_closure
    ang = 2 * np.pi * np.arange(3) / 3
    u = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)])
    three = ContactSet(0.05 * u, -u, 0.6, torsion=0.005)  # three soft fingers in a plane
    assert force_closure(three, backend=backend).force_closure
    frictionless = ContactSet(0.05 * TETRA, -TETRA, 0.0)
    fc = force_closure(frictionless, backend=backend)
    assert not fc.force_closure and fc.rank == 3


def test_epsilon_grows_with_mu():
    eps = [ferrari_canny(ContactSet(0.05 * TETRA, -TETRA, mu)) for mu in (0.1, 0.3, 0.6, 1.0)]
    assert eps[0] > 0
    assert np.all(np.diff(eps) > 0)


def test_box_on_ramp_holds_exactly_when_mu_reaches_tan_gamma():
    for gamma in (0.2, 0.5):
        bodies, contacts = box_on_ramp(gamma, 0.1)
        assert solve_equilibrium(bodies, contacts.with_mu(np.tan(gamma) + 0.01)).in_equilibrium
        no = solve_equilibrium(bodies, contacts.with_mu(np.tan(gamma) - 0.01))
        assert no.status is SolveStatus.INFEASIBLE
        assert abs(least_friction(bodies, contacts).mu - np.tan(gamma)) < 1e-3


def test_tilted_brick_force_difference_matches_closed_form():
    m, g, h, l, gamma = 1.3, 9.81, 0.1, 0.25, 0.35
    (bodies, contacts), R_WR = tilted_brick(gamma, 0.9, length=l, height=h, mass=m)
    r = solve_equilibrium(bodies, contacts)
    f_R = r.forces @ R_WR  # rows: forces in the ramp frame
    assert np.isclose(f_R[1, 2] - f_R[0, 2], m * g * h / l * np.sin(gamma), rtol=1e-5)
    assert np.isclose(f_R[:, 2].sum(), m * g * np.cos(gamma), rtol=1e-6)


def test_three_sphere_stack_needs_two_minus_root_three():
    bodies, contacts = three_sphere_stack()
    assert abs(least_friction(bodies, contacts).mu - (2 - np.sqrt(3))) < 1e-3
    ground, spheres = (2 - np.sqrt(3)) / 3, 2 - np.sqrt(3)
    mu = lambda mg, ms: np.array([mg, mg, ms, ms, ms])  # noqa: E731
    ok = solve_equilibrium(bodies, contacts.with_mu(mu(ground + .01, spheres + .01)))
    assert ok.in_equilibrium
    assert not solve_equilibrium(bodies, contacts.with_mu(mu(ground - .01, 1.0))).in_equilibrium
    assert not solve_equilibrium(bodies, contacts.with_mu(mu(1.0, spheres - .01))).in_equilibrium
    poly = solve_equilibrium(bodies, contacts.with_mu(0.4), cone="polyhedral", edges=16)
    assert poly.in_equilibrium and poly.residual < 1e-6


@pytest.mark.parametrize("kwargs, match", [
    (dict(p_FC=[[0, 0, 0]], n_F=[[0, 0, 1.0]], mu=-0.1), "mu"),
    (dict(p_FC=np.zeros((0, 3)), n_F=np.zeros((0, 3)), mu=0.5), "empty"),
    (dict(p_FC=[[0, 0, 0], [0, 0, 0]], n_F=[[0, 0, 1.0], [0, 0, -1.0]], mu=0.5), "coincide"),
    (dict(p_FC=[[0, 0, 0]], n_F=[[0, 0, 2.0]], mu=0.5), "unit"),
    (dict(p_FC=[[0, 0, 0]], n_F=[[0, 0, 1.0]], mu=0.5, torsion=-1), "torsion"),
])
def test_bad_contact_sets_raise_clear_errors(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        ContactSet(**kwargs)


def test_bad_equilibrium_input_raises():
    with pytest.raises(ScenarioError, match="no contacts"):
        Contacts([], [], np.zeros((0, 3)), np.zeros((0, 3)), 0.5)
    with pytest.raises(ScenarioError, match="mass"):
        Bodies([-1.0], [[0, 0, 0]])
    bodies, contacts = box_on_ramp(0.1, 0.5)
    with pytest.raises(ScenarioError, match="cone"):
        solve_equilibrium(bodies, contacts, cone="round")
    with pytest.raises(ScenarioError, match="mu"):
        contacts.with_mu(-0.5)
    with pytest.raises(ScenarioError, match="indices"):
        solve_equilibrium(Bodies([1.0], [[0, 0, 0.1]]),
                          Contacts([-1], [3], [[0, 0, 0]], [[0, 0, 1.0]], 0.5))
