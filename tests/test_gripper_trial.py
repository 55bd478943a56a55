"""One grasp in physics with the floating WSG 50: outcomes judged from the simulation."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from binpick.errors import ScenarioError
from binpick.experiments.clutter import remove_lifted
from binpick.experiments.grasp_trial import GraspStatus, run_grasp_trial
from binpick.loader import load_scenario
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec, Shape, solid_inertia
from binpick.scene.state import QualityReport, SceneState

SCENARIO = load_scenario({"seed": 1})
BIN = station_bins(SCENARIO.scene.bin)[0]
CENTRE = np.array(BIN.p_WB)  # floor-top centre of bin 0, in W
# Top-down: approach y_G = -z_W, closing x_G = x_W.
TOP_DOWN = RotationMatrix(np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]))
BOX = (0.04, 0.05, 0.05)  # m; x is the closing direction


def _box(size=BOX, mass=0.1, name="box"):
    shape = Shape("box", size)
    return ObjectSpec(name, mass, solid_inertia(shape, mass), (shape,))


def _state(objects, positions, scenario=SCENARIO):
    """Objects resting upright on the bin floor at ``positions`` (bottom-centre, in W)."""
    X_WO = np.array([RigidTransform(np.asarray(p, float)
                                    + [0, 0, 0.5 * o.collision[0].size[2]]).GetAsMatrix4()
                     for o, p in zip(objects, positions)]).reshape(-1, 4, 4)
    return SceneState(scenario, list(objects), X_WO, QualityReport(True, True, 0.0))


def _top_down(p_bottom, height):
    """Hand-computed grasp: pad centre at the object's mid-height above ``p_bottom``."""
    return RigidTransform(TOP_DOWN, np.asarray(p_bottom, float)
                          + [0.0, 0.0, 0.5 * height + WSG_50.pad_center_y])


@pytest.fixture(scope="module")
def single_box():
    state = _state([_box()], [CENTRE])
    return state, run_grasp_trial(state, _top_down(CENTRE, BOX[2]))


def test_single_box_is_picked(single_box):
    state, outcome = single_box
    assert outcome.status is GraspStatus.SUCCESS, outcome.reason
    assert outcome.success and outcome.lifted == (0,) and outcome.held_at_close == (0,)
    # The pads close to the box's width, less the compliant box's few-mm indentation.
    assert BOX[0] - 0.008 < outcome.width_at_close < BOX[0] + 0.001
    # Lifted the commanded 0.2 m with the gripper, in W.
    rise = outcome.X_WO_final[0, 2, 3] - state.X_WO[0, 2, 3]
    assert rise == pytest.approx(SCENARIO.execution.lift_height, abs=0.01)
    assert outcome.phase == "hold" and 0 in outcome.outside
    np.testing.assert_allclose(outcome.X_WG, _top_down(CENTRE, BOX[2]).GetAsMatrix4())
    assert outcome.timings.sim_time > 1.0 and outcome.timings.total_wall > 0


def test_trial_is_deterministic(single_box):
    state, first = single_box
    again = run_grasp_trial(state, first.X_WG)
    assert again.status is first.status
    assert again.width_at_close == first.width_at_close  # bit for bit
    np.testing.assert_array_equal(again.X_WO_final, first.X_WO_final)


def test_grasp_in_empty_space_is_a_miss():
    state = _state([_box()], [CENTRE])
    outcome = run_grasp_trial(state, _top_down(CENTRE + [0.0, 0.15, 0.0], BOX[2]))
    assert outcome.status is GraspStatus.MISS, outcome.reason
    assert outcome.lifted == () and outcome.held_at_close == ()
    assert outcome.width_at_close == pytest.approx(WSG_50.min_pad_width, abs=5e-4)
    assert outcome.phase == "close"  # stopped once the empty close was certain
    np.testing.assert_allclose(outcome.X_WO_final, state.X_WO, atol=2e-3)  # box untouched


def test_two_boxes_pressed_together_are_a_double_pick():
    half = 0.5 * BOX[0]
    state = _state([_box(), _box()], [CENTRE - [half, 0, 0], CENTRE + [half, 0, 0]])
    outcome = run_grasp_trial(state, _top_down(CENTRE, BOX[2]))
    assert outcome.status is GraspStatus.DOUBLE_PICK, outcome.reason
    assert outcome.lifted == (0, 1)
    assert 2 * BOX[0] - 0.01 < outcome.width_at_close < 2 * BOX[0]


def test_touching_the_bin_wall_aborts():
    # Pre-grasp straddles the +y wall of bin 0 (its inner half-width along W's y is 0.195).
    state = _state([_box()], [CENTRE])
    outcome = run_grasp_trial(state, _top_down(CENTRE + [0.0, 0.2, 0.0], BOX[2]))
    assert outcome.status is GraspStatus.COLLISION_ABORT
    assert "bin" in outcome.reason and np.isnan(outcome.width_at_close)
    assert outcome.timings.sim_time < 1.0  # stopped early


def test_blocked_approach_aborts():
    # A slab wider than the open fingers: the fingertips land on its top.
    slab = (0.2, 0.2, 0.05)
    state = _state([_box(slab, mass=1.0)], [CENTRE])
    outcome = run_grasp_trial(state, _top_down(CENTRE, slab[2]))
    assert outcome.status is GraspStatus.COLLISION_ABORT
    assert "blocked" in outcome.reason and outcome.phase == "approach"


def test_too_weak_a_grip_slips():
    heavy = _box(mass=3.0)  # 29 N of weight against 2 x 0.9 x 2 N of friction
    execution = dataclasses.replace(SCENARIO.execution, closing_force=2.0)
    state = _state([heavy], [CENTRE])
    outcome = run_grasp_trial(state, _top_down(CENTRE, BOX[2]), execution=execution)
    assert outcome.status is GraspStatus.SLIP, outcome.reason
    assert outcome.held_at_close == (0,) and outcome.lifted == ()


def test_a_marginal_grip_lifts_then_drops_when_shaken():
    # 1 kg against 2 x 0.9 x 10 N = 18 N of static friction: it lifts, a hard shake
    # (0.04 m, 0.5 rad at 2 Hz) overcomes it.
    execution = dataclasses.replace(SCENARIO.execution, closing_force=10.0, shake=True,
                                    shake_amplitude=0.04, shake_angle=0.5)
    state = _state([_box(mass=1.0)], [CENTRE])
    outcome = run_grasp_trial(state, _top_down(CENTRE, BOX[2]), execution=execution)
    assert outcome.status is GraspStatus.SLIP and "lifted, then dropped" in outcome.reason
    assert outcome.held_at_close == (0,) and outcome.lifted == ()


def test_remove_lifted_keeps_the_rest_where_they_ended():
    far = CENTRE + [0.1, 0.0, 0.0]
    state = _state([_box(name="a"), _box(name="b")], [CENTRE - [0.1, 0, 0], far])
    outcome = run_grasp_trial(state, _top_down(CENTRE - [0.1, 0, 0], BOX[2]),
                              cost_terms={"total": 1.5})
    assert outcome.status is GraspStatus.SUCCESS and outcome.cost_terms == {"total": 1.5}
    rest = remove_lifted(state, outcome)
    assert [o.name for o in rest.objects] == ["b"] and len(state.objects) == 2
    np.testing.assert_array_equal(rest.X_WO[0], outcome.X_WO_final[1])
    np.testing.assert_allclose(rest.X_WO[0, :3, 3], state.X_WO[1, :3, 3], atol=2e-3)
    assert rest.quality.inside_bin and rest.quality.at_rest and rest.quality.passed
    assert 0.0 <= rest.quality.max_penetration < 2e-3  # resting on the compliant floor contact
    with pytest.raises(ScenarioError, match="object poses"):
        remove_lifted(rest, outcome)


def test_an_empty_bin_is_a_miss():
    state = _state([], [])
    outcome = run_grasp_trial(state, _top_down(CENTRE, BOX[2]))
    assert outcome.status is GraspStatus.MISS and outcome.X_WO_final.shape == (0, 4, 4)
    assert len(remove_lifted(state, outcome).objects) == 0


def test_a_body_out_of_the_world_is_a_blow_up_status():
    state = _state([_box(), _box()], [CENTRE, [10.0, 0.0, 0.0]])
    outcome = run_grasp_trial(state, _top_down(CENTRE, BOX[2]))
    assert outcome.status is GraspStatus.BLEW_UP and "left the world" in outcome.reason
    assert outcome.lifted == () and outcome.outside == (0, 1)


@pytest.mark.slow
def test_single_box_survives_a_shake():
    execution = dataclasses.replace(SCENARIO.execution, shake=True)
    state = _state([_box()], [CENTRE])
    outcome = run_grasp_trial(state, _top_down(CENTRE, BOX[2]), execution=execution)
    assert outcome.status is GraspStatus.SUCCESS, outcome.reason
    assert outcome.phase == "hold_after_shake"


@pytest.mark.parametrize("X_WG, match", [
    (np.eye(3), "shape"),
    (np.full((4, 4), np.nan), "non-finite"),
    (np.diag([1.0, 1.0, -1.0, 1.0]), "rigid transform"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "rigid transform"),
])
def test_bad_grasp_poses_are_rejected(X_WG, match):
    with pytest.raises(ScenarioError, match=match):
        run_grasp_trial(_state([_box()], [CENTRE]), X_WG)


def test_planar_scenes_are_rejected():
    planar = load_scenario({"scene": {"planar": True}})
    with pytest.raises(ScenarioError, match="planar"):
        run_grasp_trial(_state([_box()], [CENTRE], planar), np.eye(4))


@pytest.mark.parametrize("data, match", [
    ({"execution": {"lift_height": 0}}, r"execution\.lift_height"),
    ({"execution": {"closing_force": -1}}, r"execution\.closing_force"),
    ({"execution": {"lifted_fraction": 1.5}}, r"execution\.lifted_fraction"),
    ({"execution": {"shake_cycles": -1}}, r"execution\.shake_cycles"),
    ({"execution": {"grip": 3}}, r"execution\.grip"),
])
def test_bad_execution_specs_name_the_field(data, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(data)


@pytest.mark.parametrize("contact_model", ["point", "hydroelastic"])
def test_other_contact_models_pick_and_abort(contact_model):
    scenario = load_scenario({"seed": 1, "physics": {"contact_model": contact_model}})
    state = _state([_box()], [CENTRE], scenario)
    # Strict hydroelastic has no point fallback: the gripper touching the rigid bin
    # must still be a collision abort, not a solver error.
    wall = run_grasp_trial(state, _top_down(CENTRE + [0.0, 0.2, 0.0], BOX[2]))
    assert wall.status is GraspStatus.COLLISION_ABORT, wall.reason
    if contact_model == "point":
        pick = run_grasp_trial(state, _top_down(CENTRE, BOX[2]))
        assert pick.status is GraspStatus.SUCCESS, pick.reason
