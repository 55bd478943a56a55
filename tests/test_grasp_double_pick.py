"""The double-pick guard: grasps whose fingers would close on two objects side by side."""

import dataclasses

import numpy as np

from _grasp_helpers import CFG, box_grid_cloud, top_down
from binpick.grasping.cost import CostReason, GraspScene
from binpick.grasping.hand_geometry import column_profile, ledge_points
from binpick.grasping.scoring import _post_check, plan_grasp, score_candidates
from binpick.models.gripper import WSG_50
from binpick.perception.cloud import ProcessedCloud

R = 0.02  # m, sphere radius


def sphere_cloud(centre, n=1500, seed=0):
    """The upper hemisphere of a sphere of radius R (the part cameras above see)."""
    v = np.random.default_rng(seed).normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return np.asarray(centre) + R * v, v


def two_spheres():
    """Two spheres side by side on the floor, touching at x = 0."""
    (a, na), (b, nb) = sphere_cloud((-R, 0.0, R)), sphere_cloud((R, 0.0, R), seed=1)
    return ProcessedCloud(np.vstack([a, b]), np.vstack([na, nb]))


def profile(X, cloud):
    valley, crease = column_profile(X[None], GraspScene.build(cloud), CFG)
    return valley[0], crease[0]


def test_touching_spheres_show_a_crease_apart_a_valley_and_one_object_neither():
    X = top_down((0.0, 0.0, R))  # closes along x across both spheres
    assert profile(X, two_spheres())[1] > 1.5  # facing normals: n_x from about +1 to -1
    (a, na), (b, nb) = sphere_cloud((-2 * R, 0.0, R)), sphere_cloud((2 * R, 0.0, R), seed=1)
    apart = ProcessedCloud(np.vstack([a, b]), np.vstack([na, nb]))  # 4 cm apart
    assert profile(X, apart)[0] > R
    a, na = sphere_cloud((0.0, 0.0, R))
    valley, crease = profile(X, ProcessedCloud(a, na))
    assert valley == 0.0 and crease < 0.5
    valley, crease = profile(X, box_grid_cloud((0.06, 0.04, 0.05)))
    assert valley == 0.0 and crease < 0.5


def test_the_guard_rejects_the_grasp_taking_both_spheres_and_keeps_one_taking_one():
    cloud = two_spheres()
    scene = GraspScene.build(cloud)
    both = top_down((0.0, 0.0, R))  # closes along x across both spheres
    one = top_down((R, 0.0, R), yaw=np.pi / 2)  # closes along y on the right sphere
    config = dataclasses.replace(CFG, contact_check=False)
    costs = score_candidates(np.stack([both, one]), scene, config)
    assert list(costs.reason) == [CostReason.OK, CostReason.OK]  # the cost alone takes both
    checked = _post_check(costs, np.arange(2), scene, config, WSG_50)
    assert list(checked.reason) == [CostReason.SECOND_OBJECT, CostReason.OK]
    # plan_grasp's choices that span the two are demoted, after every one taking one.
    plan = plan_grasp(cloud, config, np.random.default_rng(3))
    assert plan.ok and plan.top.passing[0]
    p_pad = plan.top.X_WG[:, :3, 3] + WSG_50.pad_center_y * plan.top.X_WG[:, :3, 1]
    x_G = plan.top.X_WG[:, :3, 0]
    spans = (np.abs(p_pad[:, 0]) < 0.5 * R) & (np.abs(x_G[:, 0]) > 0.7)
    assert not (spans & plan.top.passing).any()
    assert np.all(np.diff(plan.top.passing.astype(int)) <= 0)  # passing ones first
    strict = plan_grasp(cloud, dataclasses.replace(config, strict_checks=True),
                        np.random.default_rng(3))
    assert strict.top.passing.all()


def box_with_a_box_on_top(small=True):
    """A 5 x 8 x 5 cm box on the floor and a 3 x 2 x 2.5 cm box standing on its top (as
    a gelatin box on a can); the top face under the small box is hidden from cameras
    above."""
    box = box_grid_cloud((0.05, 0.08, 0.05), center=(0.0, 0.0, 0.025))
    if not small:
        return box
    p, n = box.xyz, box.normals
    hidden = (np.abs(p[:, 0]) < 0.015) & (np.abs(p[:, 1]) < 0.01) & (n[:, 2] > 0.5)
    top = box_grid_cloud((0.03, 0.02, 0.025), center=(0.0, 0.0, 0.0625))
    return ProcessedCloud(np.vstack([p[~hidden], top.xyz]), np.vstack([n[~hidden], top.normals]))


def test_the_guard_rejects_a_grasp_whose_object_carries_another_on_its_top():
    # At the station placed objects land on the target pile: grasped from below, the
    # small box standing on the big one rides along (a double pick). The small box
    # itself, and the big box alone, are fine grasps.
    # The exact normals of these boxes also show a crease (the small box's side against
    # the big one's top); with noisy normals the station's double picks showed none, so
    # the crease test is off here and the ledge alone must tell.
    config = dataclasses.replace(CFG, contact_check=False, double_pick_crease=2.5)
    under = top_down((0.0, 0.0, 0.036))  # the pads across the big box, just below its top
    high = top_down((0.0, 0.0, 0.046))  # the pads' top above the big box's: a grip on its rim
    on_top = top_down((0.0, 0.0, 0.0625))  # across the small box
    verdicts = []
    for cloud, X in ((box_with_a_box_on_top(), under), (box_with_a_box_on_top(), high),
                     (box_with_a_box_on_top(), on_top),
                     (box_with_a_box_on_top(small=False), under)):
        scene = GraspScene.build(cloud)
        costs = score_candidates(X[None], scene, config)
        assert costs.reason[0] is CostReason.OK  # the cost alone takes it
        verdicts.append(_post_check(costs, np.arange(1), scene, config, WSG_50).reason[0])
    assert verdicts == [CostReason.SECOND_OBJECT, CostReason.SECOND_OBJECT, CostReason.OK,
                        CostReason.OK]
    tall = box_grid_cloud((0.05, 0.08, 0.09), center=(0.0, 0.0, 0.045))  # grasped deep
    assert ledge_points(under[None], np.array([0.05]), GraspScene.build(tall), config)[0] == 0
