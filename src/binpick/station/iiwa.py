"""The Kuka iiwa7 with the WSG 50 in its hand, between the two bins.

The arm is drake_models' ``iiwa7_with_box_collision.sdf`` (the only iiwa7
file with collision geometry: one box per link) welded at the world origin,
the base the two-bin layout assumes. The WSG 50 is welded to ``iiwa_link_7``
at X_7G, so frame G (the WSG ``body`` frame, see ``models.gripper``) sits
0.114 m out along the flange with the fingers closing along x_G.

Control is joint-space: each iiwa joint has a PD-controlled actuator that SAP
integrates implicitly (stiff gains stay stable at 2 ms steps), with the
effort limit of the SDF, and a gravity-compensation feed-forward computed
from the arm's own model. The fingers are the WSG's PD actuators with the
closing force as their effort limit (see ``station.wsg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains, RevoluteJoint
from pydrake.systems.framework import BasicVector, LeafSystem

from binpick.errors import ScenarioError
from binpick.models.resolve import make_parser, resolve_url
from binpick.spec import PhysicsSpec
from binpick.spec.station import ArmSpec
from binpick.station.wsg import FingerGains, Wsg, actuator_of, add_wsg, require_sap

IIWA_URL = "package://drake_models/iiwa_description/sdf/iiwa7_with_box_collision.sdf"
N_JOINTS = 7
# The WSG's body frame G in the iiwa's link 7 frame.
X_7G = RigidTransform(RollPitchYaw(math.pi / 2, 0.0, math.pi / 2), [0.0, 0.0, 0.114])
# Links whose boxes sit under 1 cm from each other (and the hand) in most configurations.
WRIST_LINKS = ("iiwa_link_5", "iiwa_link_6", "iiwa_link_7")


@dataclass
class Arm:
    """Handles into a plant holding the iiwa7 and its WSG 50.

    joints: the seven iiwa joints, in order; q_lower, q_upper (rad) and v_max
    (rad/s) are their SDF limits.
    """

    plant: MultibodyPlant
    iiwa: ModelInstanceIndex
    wsg: Wsg
    joints: tuple[RevoluteJoint, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray

    @property
    def gripper_body(self):
        return self.wsg.body

    def q(self, plant_context) -> np.ndarray:
        """(7,) rad, the arm's joint positions."""
        return self.plant.GetPositions(plant_context, self.iiwa)

    def set_q(self, plant_context, q: np.ndarray) -> None:
        self.plant.SetPositions(plant_context, self.iiwa, np.asarray(q, float))

    def X_WG(self, plant_context) -> RigidTransform:
        return self.plant.EvalBodyPoseInWorld(plant_context, self.wsg.body)

    def full_q(self, q_arm: np.ndarray, q_open: float) -> np.ndarray:
        """The plant's positions with the arm at q (7,) and each finger at ``q_open`` (m);
        every other position 0 (a planning model holds only the arm and the hand)."""
        q = np.zeros(self.plant.num_positions())
        q[[j.position_start() for j in self.joints]] = q_arm
        q[[self.wsg.left.position_start(), self.wsg.right.position_start()]] = (-q_open, q_open)
        return q

    def check_q(self, q: np.ndarray, path: str) -> None:
        """ScenarioError naming ``path`` unless ``q`` (7,) is finite and within the limits."""
        q = np.asarray(q, float)
        if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
            raise ScenarioError(f"{path}={q.tolist()}; expected {N_JOINTS} finite joint angles")
        bad = np.flatnonzero((q < self.q_lower) | (q > self.q_upper))
        if bad.size:
            i = int(bad[0])
            raise ScenarioError(
                f"{path}[{i}]={q[i]:.4f} rad is outside iiwa_joint_{i + 1}'s limits "
                f"[{self.q_lower[i]:.4f}, {self.q_upper[i]:.4f}]")


def add_iiwa_with_wsg(plant: MultibodyPlant, scene_graph: SceneGraph, physics: PhysicsSpec,
                      arm: ArmSpec, closing_force: float,
                      finger_gains: FingerGains | None = None) -> Arm:
    """Add the arm, welded at the world origin, and its hand to ``plant`` (before Finalize)."""
    require_sap(physics, "the iiwa station")
    resolve_url(IIWA_URL)  # a missing drake_models is a ModelError naming the variable
    parser = make_parser(plant)
    iiwa = parser.AddModels(url=IIWA_URL)[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0", iiwa))
    wsg = add_wsg(plant, scene_graph, physics, closing_force, finger_gains)
    plant.WeldFrames(plant.GetFrameByName("iiwa_link_7", iiwa), wsg.body.body_frame(), X_7G)
    joints = tuple(plant.GetJointByName(f"iiwa_joint_{i + 1}", iiwa) for i in range(N_JOINTS))
    for joint, kp, kd in zip(joints, arm.kp, arm.kd):
        actuator_of(plant, joint).set_controller_gains(PdControllerGains(p=kp, d=kd))
    wrist = [plant.GetBodyByName(name, iiwa) for name in WRIST_LINKS] + wsg.bodies
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(
        plant.CollectRegisteredGeometries(wrist)))
    return Arm(plant, iiwa, wsg, joints,
               np.array([j.position_lower_limits()[0] for j in joints]),
               np.array([j.position_upper_limits()[0] for j in joints]),
               np.array([j.velocity_upper_limits()[0] for j in joints]))


class GravityCompensation(LeafSystem):
    """Feed-forward joint torques (7,) N m that hold the arm and its hand against gravity.

    Input ``iiwa_state`` [q, v] (14,); output ``iiwa_feedforward`` (7,). It uses the
    simulated plant's own model in a private context: what the hand carries is left
    to the PD loop (the controller knows the robot, not the objects).
    """

    def __init__(self, arm: Arm):
        super().__init__()
        self._arm = arm
        self._context = arm.plant.CreateDefaultContext()
        self._v_iiwa = np.array([j.velocity_start() for j in arm.joints])
        self.DeclareVectorInputPort("iiwa_state", BasicVector(2 * N_JOINTS))
        self.DeclareVectorOutputPort("iiwa_feedforward", BasicVector(N_JOINTS), self._calc)

    def _calc(self, context, output) -> None:
        x = self.get_input_port(0).Eval(context)
        self._arm.set_q(self._context, x[:N_JOINTS])
        tau_g = self._arm.plant.CalcGravityGeneralizedForces(self._context)
        output.SetFromVector(-tau_g[self._v_iiwa])
