"""The floating WSG 50 rig: frame G, finger geometry, base kinematics, force limit."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.trajectories import PiecewisePolynomial

from binpick.errors import ScenarioError
from binpick.loader import load_scenario
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec, Shape, solid_inertia
from binpick.station.builder import StationBuilder
from binpick.station.floating_gripper import connect_rig

TOP_DOWN = RotationMatrix(np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]))


def _box(size, mass=0.1):
    shape = Shape("box", size)
    return ObjectSpec("box", mass, solid_inertia(shape, mass), (shape,))


def _rig(objects=(), closing_force=40.0, scenario=None):
    scenario = scenario or load_scenario({})
    sb = StationBuilder(scenario)
    sb.add_objects(list(objects))
    rig = sb.add_floating_gripper(closing_force)
    sb.finalize()
    return sb.builder, sb, rig


def test_gripper_frame_is_the_sdf_body_and_pads_match_the_documented_geometry():
    builder, scene, rig = _rig()
    plant = scene.plant
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    inspector = scene.scene_graph.model_inspector()
    assert rig.body.name() == "body"
    for q in (0.0, 0.02, WSG_50.finger_travel):
        rig.set_opening(pc, q)
        X_WG = rig.X_WG(pc)
        for finger, sign in ((rig.right.child_body(), 1.0), (rig.left.child_body(), -1.0)):
            X_GF = X_WG.inverse().multiply(plant.EvalBodyPoseInWorld(pc, finger))
            spheres = [g for g in plant.GetCollisionGeometriesForBody(finger)
                       if inspector.GetShape(g).__class__.__name__ == "Sphere"]
            assert len(spheres) == 4
            p_GS = np.array([X_GF.multiply(inspector.GetPoseInFrame(g)).translation()
                             for g in spheres])
            radius = inspector.GetShape(spheres[0]).radius()
            # Pads' inner faces: x_G = +-(pad_inset + q); fingers slide along x_G.
            np.testing.assert_allclose(sign * p_GS[:, 0] - radius, WSG_50.pad_inset + q, atol=1e-6)
            # Pads span y_G around pad_center_y (toward the tips) and z_G around 0.
            assert np.mean(p_GS[:, 1]) == pytest.approx(WSG_50.pad_center_y, abs=1e-6)
            assert np.ptp(p_GS[:, 1]) == pytest.approx(2 * WSG_50.pad_half_length, abs=1e-6)
            assert np.ptp(p_GS[:, 2]) == pytest.approx(2 * WSG_50.pad_half_depth, abs=1e-6)
        assert rig.pad_width(pc) == pytest.approx(2 * (WSG_50.pad_inset + q))
    assert WSG_50.max_pad_width == pytest.approx(0.115)


def test_base_positions_reach_any_pose_including_gimbal_lock():
    builder, scene, rig = _rig()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = scene.plant.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(0)
    poses = [RigidTransform(RollPitchYaw(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-1, 1, 3))
             for _ in range(5)]
    poses.append(RigidTransform(RollPitchYaw(0.3, np.pi / 2, -0.2), [0.1, 0.2, 0.3]))
    for X_WG in poses:
        for R_WN in (RotationMatrix(), X_WG.rotation()):
            rig.set_nominal_orientation(pc, R_WN)
            q = rig.base_positions(X_WG, R_WN)
            rig.set_base_positions(pc, q)
            assert rig.X_WG(pc).IsNearlyEqualTo(X_WG, 1e-9)
            assert rig.pose_from_base(q, R_WN).IsNearlyEqualTo(X_WG, 1e-9)
        # With N at the grasp orientation the rotation joints sit at zero.
        np.testing.assert_allclose(rig.base_positions(X_WG, X_WG.rotation())[3:], 0, atol=1e-9)


@pytest.mark.parametrize("force", [15.0, 40.0])
def test_grip_force_equals_the_closing_force_limit(force):
    """Closing on a box, each finger presses with the actuator's effort limit."""
    size = (0.04, 0.05, 0.05)
    builder, scene, rig = _rig([_box(size)], closing_force=force)
    plant = scene.plant
    p_WO = np.array(scene.bins[0].p_WB) + [0.0, 0.0, 0.025]
    X_WG = RigidTransform(TOP_DOWN, p_WO + [0.0, 0.0, WSG_50.pad_center_y])
    q = rig.base_positions(X_WG, TOP_DOWN)
    base = PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.column_stack([q, q]))
    opening = PiecewisePolynomial.FirstOrderHold([0.0, 0.4, 1.0], [[0.03, -0.02, -0.02]])
    connect_rig(builder, rig, base, opening)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    pc = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetFreeBodyPose(pc, scene.bodies[0], RigidTransform(p_WO))
    rig.set_nominal_orientation(pc, TOP_DOWN)
    rig.set_base_positions(pc, q)
    rig.set_opening(pc, 0.03)
    simulator.AdvanceTo(0.8)
    results = plant.get_contact_results_output_port().Eval(pc)
    inspector = plant.get_geometry_query_input_port().Eval(pc).inspector()
    right, box = rig.right.child_body().index(), scene.bodies[0].index()
    f_W = np.zeros(3)
    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        s = info.contact_surface()
        a = plant.GetBodyFromFrameId(inspector.GetFrameId(s.id_M())).index()
        b = plant.GetBodyFromFrameId(inspector.GetFrameId(s.id_N())).index()
        if {a, b} == {right, box}:
            f_W += info.F_Ac_W().translational() * (1.0 if a == right else -1.0)
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        if {a, b} == {right, box}:  # contact_force() acts on body B
            f_W += info.contact_force() * (1.0 if b == right else -1.0)
    x_G = TOP_DOWN.col(0)
    assert f_W @ x_G == pytest.approx(force, rel=0.05)  # the box pushes the finger outward
    assert rig.pad_width(pc) < size[0]


def test_rig_rejects_a_solver_without_pd_actuators_and_bad_forces():
    tamsi = load_scenario({"physics": {"discrete_contact_approximation": "tamsi"}})
    with pytest.raises(ScenarioError, match="discrete_contact_approximation='tamsi'"):
        _rig(scenario=tamsi)
    with pytest.raises(ScenarioError, match="closing_force"):
        _rig(closing_force=0.0)


def test_missing_models_folder_is_a_model_error_naming_the_variable(monkeypatch, tmp_path):
    from binpick.errors import ModelError

    monkeypatch.setenv("BINPICK_DRAKE_MODELS", str(tmp_path))
    with pytest.raises(ModelError, match="BINPICK_DRAKE_MODELS"):
        _rig()


def test_finger_contact_material_is_the_scenes():
    scenario = load_scenario({"physics": {"static_friction": 0.8, "dynamic_friction": 0.6}})
    builder, scene, rig = _rig(scenario=scenario)
    inspector = scene.scene_graph.model_inspector()
    geometries = [g for b in rig.bodies for g in scene.plant.GetCollisionGeometriesForBody(b)]
    assert len(geometries) == 1 + 2 * 5  # palm box; per finger a box and four tip spheres
    for g in geometries:
        props = inspector.GetProximityProperties(g)
        friction = props.GetProperty("material", "coulomb_friction")
        assert (friction.static_friction(), friction.dynamic_friction()) == (0.8, 0.6)
        assert props.HasProperty("material", "point_contact_stiffness")
        is_sphere = inspector.GetShape(g).__class__.__name__ == "Sphere"
        # Tip spheres are point contacts; boxes are hydroelastic.
        assert props.HasProperty("hydroelastic", "compliance_type") != is_sphere


def test_motion_plan_follows_the_documented_sequence():
    from binpick.planning.floating_motion import plan_motion

    _, _, rig = _rig()
    scenario = load_scenario({})
    execution, pregrasp = scenario.execution, scenario.grasp.pregrasp_distance
    X_WG = RigidTransform(TOP_DOWN, [0.0, -0.6, 0.15])
    motion = plan_motion(X_WG, execution, clear_height=0.3, rig=rig, q_open=WSG_50.finger_travel,
                         pregrasp_distance=pregrasp)
    assert [p[0] for p in motion.phases] == ["descend", "approach", "close", "lift", "hold"]
    y_G = TOP_DOWN.col(1)
    np.testing.assert_allclose(motion.X_WG_pre.translation(),
                               X_WG.translation() - pregrasp * y_G)
    # The start is straight above the pre-grasp, with the fingertips at the clear height.
    start = motion.X_WG_start.translation()
    np.testing.assert_allclose(start[:2], motion.X_WG_pre.translation()[:2])
    assert start[2] - WSG_50.fingertip_y == pytest.approx(0.3)
    np.testing.assert_allclose(motion.X_WG_lift.translation() - X_WG.translation(),
                               [0, 0, execution.lift_height])
    # Commanded base positions pass through each pose at the phase boundaries, at rest.
    for name, X in (("descend", motion.X_WG_pre), ("approach", X_WG),
                    ("close", X_WG), ("lift", motion.X_WG_lift)):
        t = motion.end_of(name)
        q = motion.base.value(t)[:, 0]
        assert rig.pose_from_base(q, motion.R_WN).IsNearlyEqualTo(X, 1e-9)
        np.testing.assert_allclose(motion.base.EvalDerivative(t, 1)[:, 0], 0, atol=1e-9)
    # Peak approach speed is the spec's.
    t0, t1 = motion.phases[1][1:]
    ts = np.linspace(t0, t1, 101)
    speed = max(np.linalg.norm(motion.base.EvalDerivative(t, 1)[:3, 0]) for t in ts)
    assert speed == pytest.approx(execution.approach_speed, rel=1e-3)
    # Fingers stay open until the close, then the command goes past fully closed.
    assert motion.opening.value(motion.phases[2][1])[0, 0] == pytest.approx(WSG_50.finger_travel)
    assert motion.opening.value(motion.end_of("close"))[0, 0] < 0
