"""Batch scoring: ranking, top-K, statuses, bad input (the SceneGraph-baseline agreement
runs the benchmark script: test_benchmark_scripts.py)."""

import dataclasses
import json

import numpy as np
import pytest

from _grasp_helpers import CFG, Y_MID, box_grid_cloud, top_down
from binpick.errors import ScenarioError
from binpick.grasping import samplers as S
from binpick.grasping.cost import CostReason, GraspScene
from binpick.grasping.scoring import (
    PlanStatus,
    plan_grasp,
    pose_distance,
    score_candidates,
    top_k_unique,
)
from binpick.grasping.synthetic import demo_pile, sample_shapes_cloud
from binpick.loader import load_scenario
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.perception.cloud import CloudStatus, ProcessedCloud
from binpick.spec import BinSpec
from binpick.spec.grasp import PRIMARY_SAMPLERS

BINS = station_bins(BinSpec())


@pytest.fixture(scope="module")
def pile_cloud():
    rng = np.random.default_rng(11)
    return sample_shapes_cloud(demo_pile(BINS[0], rng), rng, 1500, floor_z=0.0)


def test_chunking_does_not_change_results(pile_cloud):
    scene = GraspScene.build(pile_cloud, BINS)
    X = S.antipodal(scene, CFG, np.random.default_rng(1))
    a = score_candidates(X, scene, dataclasses.replace(CFG, chunk_size=7))
    b = score_candidates(X, scene, dataclasses.replace(CFG, chunk_size=1000))
    np.testing.assert_array_equal(a.total, b.total)
    np.testing.assert_array_equal(a.reason, b.reason)


def test_plan_grasp_ranks_and_deduplicates(pile_cloud):
    result = plan_grasp(pile_cloud, CFG, np.random.default_rng(2), bins=BINS)
    assert result.status is PlanStatus.OK and result.ok
    assert set(result.counts) == set(PRIMARY_SAMPLERS)  # the fallback was not needed
    assert all(n > 0 for n, _ in result.counts.values())
    total = result.candidates.total
    finite = total[np.isfinite(total)]
    assert 0 < len(finite) < len(total)
    assert np.all(np.isfinite(total[:len(finite)]))  # finite first, infinite last
    assert np.all(np.diff(finite) >= 0)
    top = result.top
    assert 1 <= len(top) <= CFG.top_k and np.all(np.isfinite(top.total))
    assert top.total[0] == finite[0]
    np.testing.assert_array_equal(result.best_X_WG, top.X_WG[0])
    for k in range(len(top)):
        d = pose_distance(np.delete(top.X_WG, k, axis=0), top.X_WG[k], CFG.dedup_rot_scale)
        assert np.all(d >= CFG.dedup_distance)
    # The same seed gives the same plan.
    again = plan_grasp(pile_cloud, CFG, np.random.default_rng(2), bins=BINS)
    np.testing.assert_array_equal(again.top.X_WG, top.X_WG)


def test_pose_distance_knows_the_gripper_symmetry():
    X = top_down((0.1, 0.2, 0.3), yaw=0.4)
    flipped = X.copy()
    flipped[:3, :3] = X[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # half turn about y_G
    assert pose_distance(flipped[None], X, 0.05)[0] == pytest.approx(0.0, abs=1e-7)
    turned = top_down((0.1, 0.2, 0.3), yaw=0.4 + 0.2)
    assert pose_distance(turned[None], X, 0.05)[0] == pytest.approx(0.05 * 0.2)


def test_top_k_unique_drops_near_duplicates():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    scene = GraspScene.build(cloud)
    X = np.array([top_down((0, 0, 0)), top_down((0.001, 0, 0)), top_down((0, 0, 0), yaw=1.0)])
    costs = score_candidates(X, scene, CFG)
    keep = top_k_unique(costs, 10, CFG.dedup_distance, CFG.dedup_rot_scale)
    # The 1 mm shift is centred away: candidates 0 and 1 become the same grasp.
    assert len(keep) == 2 and 2 in keep


def test_no_feasible_candidate_is_a_status_not_an_error():
    # A flat patch lying on the floor: every hand's fingertips would go through the floor.
    floor = BINS[0].p_WB
    g = np.arange(-0.05, 0.05, 0.004)
    U, V = np.meshgrid(g, g)
    xyz = np.column_stack([U.ravel() + floor[0], V.ravel() + floor[1], np.full(U.size, 0.002)])
    normals = np.tile([0.0, 0.0, 1.0], (len(xyz), 1))
    result = plan_grasp(ProcessedCloud(xyz, normals), CFG, np.random.default_rng(0), bins=BINS)
    assert result.status is PlanStatus.NO_GRASP and not result.ok
    assert result.best_X_WG is None and len(result.top) == 0
    assert len(result.candidates) > 0 and not np.any(result.candidates.finite)
    # Files store the plain value.
    assert json.dumps({"status": result.status}) == '{"status": "no_grasp"}'
    counts = result.reason_counts()
    assert list(counts) == sorted(counts) and "ok" not in counts
    assert sum(counts.values()) == len(result.candidates)


def test_empty_cloud_gives_a_status():
    result = plan_grasp(ProcessedCloud.empty_cloud("ok"), CFG, np.random.default_rng(0))
    assert result.status is CloudStatus.EMPTY and result.status == "empty_cloud"
    result = plan_grasp(ProcessedCloud.empty_cloud(CloudStatus.EMPTY_CROP), CFG,
                        np.random.default_rng(0))
    assert result.status is CloudStatus.EMPTY_CROP and result.best_X_WG is None
    with pytest.raises(ScenarioError, match="no_depth"):
        ProcessedCloud.empty_cloud("no_point")


def test_candidates_on_an_empty_cloud_have_nothing_between_the_fingers():
    scene = GraspScene.build(ProcessedCloud.empty_cloud(CloudStatus.EMPTY_CROP))
    X = np.stack([top_down((0, 0, 0)), top_down((0.1, 0, 0))])
    costs = score_candidates(X, scene, CFG)
    assert np.all(np.isinf(costs.total))
    assert list(costs.reason) == [CostReason.NO_POINTS_BETWEEN] * 2
    np.testing.assert_array_equal(costs.vertical, CFG.alpha * X[:, 2, 1])


def _cloud_with(normals):
    xyz = np.random.default_rng(0).uniform(-0.05, 0.05, (len(normals), 3))
    return ProcessedCloud(xyz, normals)


@pytest.mark.parametrize("normals,match", [
    (np.tile([0.0, 0.0, 0.0], (10, 1)), "non-unit"),  # missing normals (zeros)
    (np.tile([0.0, 0.0, 2.0], (10, 1)), "non-unit"),
    (np.vstack([np.tile([0.0, 0.0, 1.0], (9, 1)), [[np.nan, 0, 1]]]), "index 9"),
])
def test_bad_normals_raise(normals, match):
    with pytest.raises(ScenarioError, match=match):
        plan_grasp(_cloud_with(normals), CFG, np.random.default_rng(0))


def test_malformed_clouds_raise():
    class NoNormals:
        xyz = np.zeros((3, 3))
        normals = None

    with pytest.raises(ScenarioError, match="no normals"):
        GraspScene.build(NoNormals())
    with pytest.raises(ScenarioError, match="normals"):
        ProcessedCloud(np.zeros((4, 3)), np.zeros((0, 3)))
    bad = ProcessedCloud(np.array([[0.0, np.nan, 0.0]]), np.array([[0.0, 0.0, 1.0]]))
    with pytest.raises(ScenarioError, match="non-finite points"):
        GraspScene.build(bad)
    with pytest.raises(ScenarioError, match="None"):
        GraspScene.build(None)


@pytest.mark.parametrize("field,value,match", [
    ("alpha", -1.0, "grasp.alpha"),
    ("alpha", float("nan"), "grasp.alpha"),
    ("opening", 0.2, "grasp.opening"),
    ("opening", 0.0, "grasp.opening"),
    ("samplers", ("antipodal", "magic"), "grasp.samplers"),
    ("samplers", (), "grasp.samplers"),
    ("chunk_size", 0, "grasp.chunk_size"),
    ("friction_cone_angle", 2.0, "grasp.friction_cone_angle"),
    ("curvature_depth_min", 0.5, "curvature_depth_min"),
    ("dedup_distance", -0.1, "grasp.dedup_distance"),
    ("max_approach_angle", 0.0, "grasp.max_approach_angle"),
    ("max_closing_tilt", 2.0, "grasp.max_closing_tilt"),
    ("max_closing_tilt", float("nan"), "grasp.max_closing_tilt"),
])
def test_invalid_config_raises(field, value, match):
    bad = dataclasses.replace(CFG, **{field: value})
    with pytest.raises(ScenarioError, match=match):
        bad.validate(max_separation=WSG_50.max_separation)
    with pytest.raises(ScenarioError, match=match):
        plan_grasp(box_grid_cloud((0.06, 0.06, 0.06)), bad, np.random.default_rng(0))


def test_scenario_grasp_section_loads_strictly():
    s = load_scenario({"grasp": {"alpha": 5.0, "samplers": ["raycast"], "top_k": 3}})
    assert s.grasp.alpha == 5.0 and s.grasp.samplers == ("raycast",) and s.grasp.top_k == 3
    with pytest.raises(ScenarioError, match="grasp.bogus"):
        load_scenario({"grasp": {"bogus": 1}})
    with pytest.raises(ScenarioError, match="grasp.alpha"):
        load_scenario({"grasp": {"alpha": -2.0}})


def test_bad_candidates_and_arguments_raise():
    scene = GraspScene.build(box_grid_cloud((0.06, 0.06, 0.06)))
    with pytest.raises(ScenarioError, match="shape"):
        score_candidates(np.zeros((3, 3, 3)), scene, CFG)
    X = top_down((0, 0, 0))
    X[0, 0] = 3.0
    with pytest.raises(ScenarioError, match="rotation"):
        score_candidates(X[None], scene, CFG)
    with pytest.raises(ScenarioError, match="NaN"):
        score_candidates(np.full((1, 4, 4), np.nan), scene, CFG)
    with pytest.raises(ScenarioError, match="Generator"):
        plan_grasp(box_grid_cloud((0.06, 0.06, 0.06)), CFG, 42)
    with pytest.raises(ScenarioError, match="OrientedBox"):
        GraspScene.build(box_grid_cloud((0.06, 0.06, 0.06)), obstacles=[(np.eye(4), (1, 1, 1))])


def test_empty_candidate_batch():
    scene = GraspScene.build(box_grid_cloud((0.06, 0.06, 0.06)))
    out = score_candidates(np.zeros((0, 4, 4)), scene, CFG)
    assert len(out) == 0 and len(out.reason) == 0
    assert out.reason_counts() == dict.fromkeys(CostReason, 0)


def test_each_candidate_reports_the_first_check_it_fails():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    X = np.stack([top_down((0, 0, 0)), top_down((0, 0, 0.3)), top_down((0, 0, 0.3)),
                  top_down((0, 0, 0), yaw=0.3)])
    costs = score_candidates(X, GraspScene.build(cloud), CFG)
    assert list(costs.reason) == [CostReason.OK, CostReason.NO_POINTS_BETWEEN,
                                  CostReason.NO_POINTS_BETWEEN, CostReason.OK]
    np.testing.assert_array_equal(costs.reason == CostReason.OK, costs.finite)
    counts = costs.reason_counts()
    assert list(counts) == list(CostReason)  # every reason, in check order
    assert counts[CostReason.OK] == 2 and counts[CostReason.NO_POINTS_BETWEEN] == 2
    assert sum(counts.values()) == len(X)
    # A rejection keeps the poses and terms, and reports its reason.
    bad = costs.rejected([0], CostReason.CONTACTS_NOT_ANTIPODAL)
    assert bad.reason[0] is CostReason.CONTACTS_NOT_ANTIPODAL and np.isinf(bad.total[0])
    assert bad.reason[3] is CostReason.OK and bad.total[3] == costs.total[3]
    np.testing.assert_array_equal(bad.X_WG, costs.X_WG)
    # Order and selection carry the reasons along.
    np.testing.assert_array_equal(costs.take([3, 1]).reason, costs.reason[[3, 1]])


def test_a_cloud_spanning_kilometres_is_rejected():
    xyz = np.array([[0.0, 0.0, 0.0], [1e9, 1e9, 1e9]])
    cloud = ProcessedCloud(xyz, np.tile([0.0, 0.0, 1.0], (2, 1)))
    with pytest.raises(ScenarioError, match="workspace"):
        score_candidates(top_down((0, 0, 0))[None], GraspScene.build(cloud), CFG)


def test_contact_check_rejects_a_hand_closing_across_a_corner():
    from binpick.grasping.hand_geometry import contact_alignment
    from binpick.grasping.scoring import _post_check

    scene = GraspScene.build(box_grid_cloud((0.06, 0.06, 0.06), bottom=True))
    square = top_down((0.0, 0.0, 0.02))
    corner = top_down((0.0, 0.0, 0.02), yaw=np.radians(35.0))  # closes across two faces
    a_square, a_corner = contact_alignment(np.stack([square, corner]), scene, CFG)
    assert a_square == pytest.approx(1.0)
    assert a_corner < np.cos(CFG.contact_angle) < a_square
    # In plan_grasp, the corner grasp is rejected with its own reason.
    on = dataclasses.replace(CFG, contact_check=True, double_pick_guard=False)
    costs = score_candidates(np.stack([square, corner]), scene, on)
    assert list(costs.reason) == [CostReason.OK, CostReason.OK]
    checked = _post_check(costs, np.arange(2), scene, on, WSG_50)
    assert list(checked.reason) == [CostReason.OK, CostReason.CONTACTS_NOT_ANTIPODAL]


def test_a_tilted_hand_is_tier_one_only_while_its_closing_axis_stays_level():
    from binpick.grasping.cost import CandidateCosts
    from binpick.grasping.scoring import _post_check

    def turned(axis: int, angle: float) -> np.ndarray:
        """top_down's hand turned about its own G axis (0: roll, closing axis level; 2:
        pitch, closing axis tilted) by ``angle`` about the grasp's centre."""
        X = top_down((0.0, 0.0, 0.02))
        p_WC = X[:3, 3] + X[:3, :3] @ [0.0, Y_MID, 0.0]
        X[:3, :3] = X[:3, :3] @ S._axis_rotations(np.array([angle]), axis)[0]
        X[:3, 3] = p_WC - X[:3, :3] @ [0.0, Y_MID, 0.0]
        return X

    tilt = CFG.max_hand_tilt + np.radians(10.0)
    X = np.stack([top_down((0.0, 0.0, 0.02)), turned(0, tilt), turned(2, tilt)])
    M = len(X)
    costs = CandidateCosts(X, np.zeros(M), np.zeros(M), np.zeros(M), np.full(M, 50),
                           np.full(M, 0.05), np.zeros(M), np.zeros(M, np.int8))
    config = dataclasses.replace(CFG, contact_check=False, double_pick_guard=False,
                                 torque_check=False)
    scene = GraspScene.build(box_grid_cloud((0.05, 0.05, 0.05), bottom=True))
    checked = _post_check(costs, np.arange(M), scene, config, WSG_50)
    assert list(checked.reason) == [CostReason.OK, CostReason.TILTED, CostReason.PITCHED]
    assert list(checked.tier) == [0, 1, 2]
    assert checked.total[2] > checked.total[1] > checked.total[0]
