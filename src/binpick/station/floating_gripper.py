"""The floating-gripper rig: a Schunk WSG 50 on an actuated 6-DoF base.

The gripper is drake_models' ``schunk_wsg_50_with_tip.sdf`` with its own
collision geometry (palm box, finger boxes and the four 1 mm fingertip
contact spheres per finger). Its proximity properties are replaced by the
scene's (friction, dissipation and stiffness from the scenario's
PhysicsSpec): rigid hydroelastic boxes and point-contact tip spheres (see
``station.wsg.assign_contact_properties``).

Gripper frame G (shared with the grasp planner: the planner's X_WG goes to
this rig unchanged) is exactly the SDF's ``body`` link frame:

- origin: the centre of the palm block (collision box 0.146 x 0.0725 x 0.05 m);
- x_G: the closing direction (the fingers slide along -x_G and +x_G);
- y_G: the approach direction, from the palm toward the fingertips;
- z_G = x_G x y_G, across the width of the finger pads.

Each fingertip pad is four 1 mm spheres whose centres span y_G in
[0.0981, 0.1181] m and z_G in [-0.01, 0.01] m, so the pad centre is
p_GF = (0, 0.1081, 0) m (``WSG_50.pad_center_y``): put this point at the middle
of what is to be grasped. The finger boxes (0.012 x 0.082 x 0.02 m, centred
at y_G = 0.0771 m) end at y_G = 0.1181 m (``WSG_50.fingertip_y``); the spheres reach
0.1191 m. The pads' inner faces sit at x_G = -(0.0025 + q) and
+(0.0025 + q), where q in [0, 0.055] m (``WSG_50.finger_travel``) is each
finger joint's travel (3 mm inward of the finger boxes' faces); the pad-to-pad
width (``WSG_50.pad_width(2 q)``) therefore ranges from 0.005 m (closed) to
0.115 m (open). Against the default
compliant objects the point-contact tips sink about 1 mm at 40 N, so the
width at close reads about 2 mm under the object's width.

The base is not free: three prismatic joints (along x_W, y_W, z_W) and three
revolute joints (yaw, pitch, roll about the axes of a nominal frame N, whose
orientation R_WN is a context parameter) carry the WSG body. Every joint,
base and fingers alike, has a PD-controlled actuator that SAP integrates
implicitly, with an effort limit; the two finger joints are tied by a
coupler constraint so they close symmetrically, like the real belt drive.
Base positions are q_base = (x, y, z, yaw, pitch, roll) with
X_WG = (R_WN * RollPitchYaw(roll, pitch, yaw), (x, y, z)); setting R_WN to
the grasp orientation keeps the rotation joints far from gimbal lock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
)
from pydrake.systems.framework import LeafSystem
from pydrake.trajectories import Trajectory

from binpick.models.gripper import WSG_50
from binpick.spec import PhysicsSpec
from binpick.station.wsg import FingerGains, add_wsg, require_sap


@dataclass(frozen=True)
class RigGains:
    """PD gains and effort limits of the rig's actuators (SI units).

    Translation: N/m, N s/m, N. Rotation: N m/rad, N m s/rad, N m.
    Fingers: N/m, N s/m (the force limit comes from ExecutionSpec.closing_force).
    finger_overclose: m, how far past fully closed the finger command goes, so
        the grip force saturates at the limit however thin the object.
    link_mass: kg, each of the five small links between the base joints.
    """

    kp_translation: float = 4000.0
    kd_translation: float = 150.0
    effort_translation: float = 80.0
    kp_rotation: float = 300.0
    kd_rotation: float = 25.0
    effort_rotation: float = 30.0
    kp_finger: float = 4000.0
    kd_finger: float = 40.0
    finger_overclose: float = 0.02
    link_mass: float = 0.01


@dataclass
class GripperRig:
    """Handles into a plant holding the floating WSG 50 (see the module docstring).

    wsg: the WSG model instance (actuators: left, right finger).
    base: the instance of the six base joints and their links.
    body: the WSG body, whose frame is G.
    """

    plant: MultibodyPlant
    wsg: ModelInstanceIndex
    base: ModelInstanceIndex
    body: RigidBody
    left: PrismaticJoint
    right: PrismaticJoint
    base_joints: tuple
    nominal: FixedOffsetFrame
    gains: RigGains

    @property
    def bodies(self) -> list[RigidBody]:
        """Every rigid body of the WSG (palm and fingers)."""
        p = self.plant
        return [p.get_body(i) for i in p.GetBodyIndices(self.wsg)]

    @property
    def finger_bodies(self) -> tuple[RigidBody, RigidBody]:
        return self.left.child_body(), self.right.child_body()

    @property
    def joints(self) -> tuple:
        """The eight actuated joints in rig order: six base joints, then left, right finger."""
        return tuple(self.base_joints) + (self.left, self.right)

    def actuator_order(self, instance: ModelInstanceIndex) -> np.ndarray:
        """For ``instance``'s actuators (in JointActuatorIndex order), their joints'
        positions in ``joints`` (rig order)."""
        p = self.plant
        where = {j.index(): k for k, j in enumerate(self.joints)}
        return np.array([where[p.get_joint_actuator(i).joint().index()]
                         for i in p.GetJointActuatorIndices(instance)], dtype=int)

    def set_nominal_orientation(self, plant_context, R_WN: RotationMatrix) -> None:
        """Set the nominal frame N that the yaw-pitch-roll joints rotate from."""
        self.nominal.SetPoseInParentFrame(plant_context, RigidTransform(R_WN, np.zeros(3)))

    def nominal_orientation(self, plant_context) -> RotationMatrix:
        return self.nominal.GetPoseInParentFrame(plant_context).rotation()

    def base_positions(self, X_WG: RigidTransform, R_WN: RotationMatrix) -> np.ndarray:
        """q_base (6,) = (x, y, z, yaw, pitch, roll) that puts G at ``X_WG``."""
        rpy = RollPitchYaw(R_WN.inverse().multiply(X_WG.rotation()))
        r, p, y = rpy.vector()
        return np.concatenate([X_WG.translation(), [y, p, r]])

    @staticmethod
    def pose_from_base(q_base: np.ndarray, R_WN: RotationMatrix) -> RigidTransform:
        """X_WG for base positions ``q_base`` (6,)."""
        q_base = np.asarray(q_base, float)
        R = R_WN.multiply(RollPitchYaw(q_base[5], q_base[4], q_base[3]).ToRotationMatrix())
        return RigidTransform(R, q_base[:3])

    def set_base_positions(self, plant_context, q_base: np.ndarray) -> None:
        for joint, q in zip(self.base_joints, q_base):
            if isinstance(joint, PrismaticJoint):
                joint.set_translation(plant_context, q)
            else:
                joint.set_angle(plant_context, q)

    def set_opening(self, plant_context, q_open: float) -> None:
        """Set both fingers to per-finger travel ``q_open`` (m; separation 2 q_open)."""
        self.left.set_translation(plant_context, -q_open)
        self.right.set_translation(plant_context, q_open)

    def opening(self, plant_context) -> float:
        """m, the mean per-finger travel q (half the finger separation)."""
        return 0.5 * (self.right.get_translation(plant_context)
                      - self.left.get_translation(plant_context))

    def pad_width(self, plant_context) -> float:
        """m, the pad-to-pad width between the fingertips (WSG_50.pad_width)."""
        return float(WSG_50.pad_width(2.0 * self.opening(plant_context)))

    def X_WG(self, plant_context) -> RigidTransform:
        return self.plant.EvalBodyPoseInWorld(plant_context, self.body)

    def carried_mass(self) -> float:
        """kg carried by the vertical base joint (the WSG plus the links after it)."""
        p = self.plant
        links = [p.get_body(i) for i in p.GetBodyIndices(self.base)]
        after_z = [b for b in links if b.name() not in ("base_x", "base_y")]
        return sum(b.default_mass() for b in self.bodies + after_z)


def add_floating_wsg(plant: MultibodyPlant, scene_graph: SceneGraph, physics: PhysicsSpec,
                     closing_force: float, gains: RigGains | None = None,
                     name: str = "wsg") -> GripperRig:
    """Add the WSG 50 on its actuated floating base to ``plant`` (before Finalize).

    closing_force: N, the effort limit of each finger actuator.
    Raises ScenarioError when the plant's solver cannot run PD-controlled
    actuators and coupler constraints (only the SAP family can).
    """
    gains = gains or RigGains()
    require_sap(physics, "the floating gripper")
    hand = add_wsg(plant, scene_graph, physics, closing_force,
                   FingerGains(gains.kp_finger, gains.kd_finger), name)
    wsg, body, left, right = hand.instance, hand.body, hand.left, hand.right

    base = plant.AddModelInstance(f"{name}_base")
    link_inertia = SpatialInertia.SolidBoxWithMass(gains.link_mass, 0.01, 0.01, 0.01)
    links = [plant.AddRigidBody(f"base_{n}", base, link_inertia)
             for n in ("x", "y", "z", "yaw", "pitch")]
    nominal = plant.AddFrame(FixedOffsetFrame("nominal", links[2].body_frame(),
                                              RigidTransform()))
    frames = [plant.world_frame()] + [b.body_frame() for b in links[:2]]
    joints = [plant.AddJoint(PrismaticJoint(f"base_{a}", parent, child.body_frame(), axis))
              for a, parent, child, axis in zip("xyz", frames, links[:3], np.eye(3))]
    rot_parents = [nominal, links[3].body_frame(), links[4].body_frame()]
    rot_children = [links[3].body_frame(), links[4].body_frame(), body.body_frame()]
    for n, parent, child, axis in zip(("yaw", "pitch", "roll"), rot_parents, rot_children,
                                      np.eye(3)[::-1]):
        joints.append(plant.AddJoint(RevoluteJoint(f"base_{n}", parent, child, axis)))

    for i, joint in enumerate(joints):
        trans = i < 3
        actuator = plant.AddJointActuator(
            f"{joint.name()}_motor", joint,
            gains.effort_translation if trans else gains.effort_rotation)
        actuator.set_controller_gains(PdControllerGains(
            p=gains.kp_translation if trans else gains.kp_rotation,
            d=gains.kd_translation if trans else gains.kd_rotation))
    return GripperRig(plant, wsg, base, body, left, right, tuple(joints), nominal, gains)


class RigCommander(LeafSystem):
    """Desired states and feed-forward efforts for the rig's PD-controlled actuators.

    base_trajectory: q_base(t), (6,) per time (see the module docstring).
    opening_trajectory: the commanded per-finger opening q(t), (1,), m.
    feedforward: (8,) efforts in rig order (N, N m), e.g. gravity compensation.
    Outputs, per model instance of the rig, ``<instance>_desired_state`` [qd, vd]
    and ``<instance>_actuation`` in that instance's actuator order.
    """

    def __init__(self, rig: GripperRig, base_trajectory: Trajectory,
                 opening_trajectory: Trajectory, feedforward: np.ndarray):
        super().__init__()
        self._base = base_trajectory
        self._base_v = base_trajectory.MakeDerivative()
        self._open = opening_trajectory
        self._open_v = opening_trajectory.MakeDerivative()
        self._feedforward = np.asarray(feedforward, float)
        plant = rig.plant
        for instance in (rig.base, rig.wsg):
            order = rig.actuator_order(instance)
            name = plant.GetModelInstanceName(instance)
            self.DeclareVectorOutputPort(
                f"{name}_desired_state", 2 * len(order),
                lambda context, out, order=order: out.SetFromVector(
                    self._desired(context.get_time(), order)))
            self.DeclareVectorOutputPort(
                f"{name}_actuation", len(order),
                lambda context, out, order=order: out.SetFromVector(self._feedforward[order]))

    def commanded(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v), each (8,) in rig order, at time ``t`` (s)."""
        q_open = self._open.value(t)[0, 0]
        v_open = self._open_v.value(t)[0, 0]
        q = np.concatenate([self._base.value(t)[:, 0], [-q_open, q_open]])
        v = np.concatenate([self._base_v.value(t)[:, 0], [-v_open, v_open]])
        return q, v

    def _desired(self, t: float, order: np.ndarray) -> np.ndarray:
        q, v = self.commanded(t)
        return np.concatenate([q[order], v[order]])


def connect_rig(builder, rig: GripperRig, base_trajectory: Trajectory,
                opening_trajectory: Trajectory) -> RigCommander:
    """Add a RigCommander driving ``rig`` (after Finalize) and wire it to the plant.

    The weight the vertical base joint carries is fed forward on that joint
    (gravity compensation of the gripper, not of what it holds).
    """
    plant = rig.plant
    feedforward = np.zeros(8)
    gravity = np.linalg.norm(plant.gravity_field().gravity_vector())
    feedforward[2] = rig.carried_mass() * gravity
    commander = builder.AddSystem(RigCommander(rig, base_trajectory, opening_trajectory,
                                               feedforward))
    commander.set_name("wsg_commander")
    for instance in (rig.base, rig.wsg):
        name = plant.GetModelInstanceName(instance)
        builder.Connect(commander.GetOutputPort(f"{name}_desired_state"),
                        plant.get_desired_state_input_port(instance))
        builder.Connect(commander.GetOutputPort(f"{name}_actuation"),
                        plant.get_actuation_input_port(instance))
    return commander
