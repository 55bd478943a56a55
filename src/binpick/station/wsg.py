"""The Schunk WSG 50 in a plant: parsed from drake_models, with the scene's contact
material and PD-driven fingers tied by a coupler (the real belt drive).

Both grippers of the project use it: the floating rig and the iiwa's hand.
The gripper frame G is the SDF's ``body`` link frame (see ``models.gripper``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydrake.geometry import RoleAssign, SceneGraph, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    JointActuator,
    JointActuatorIndex,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    RigidBody,
)

from binpick.errors import ScenarioError
from binpick.models.gripper import SDF_URL
from binpick.models.register import proximity_properties
from binpick.models.resolve import make_parser, resolve_url
from binpick.spec import PhysicsSpec

# Only SAP-family solvers run PD-controlled actuators and coupler constraints.
SAP_APPROXIMATIONS = ("sap", "lagged", "similar")


@dataclass(frozen=True)
class FingerGains:
    """PD gains of each finger actuator: N/m, N s/m (the force limit is the closing force)."""

    kp: float = 4000.0
    kd: float = 40.0


@dataclass
class Wsg:
    """Handles into a plant's WSG 50: its model instance, palm body (frame G), fingers."""

    plant: MultibodyPlant
    instance: ModelInstanceIndex
    body: RigidBody
    left: PrismaticJoint
    right: PrismaticJoint

    @property
    def bodies(self) -> list[RigidBody]:
        """Every rigid body of the WSG (palm and fingers)."""
        return [self.plant.get_body(i) for i in self.plant.GetBodyIndices(self.instance)]

    @property
    def finger_bodies(self) -> tuple[RigidBody, RigidBody]:
        return self.left.child_body(), self.right.child_body()

    def opening(self, plant_context) -> float:
        """m, the mean finger-joint opening (per finger)."""
        return 0.5 * (self.right.get_translation(plant_context)
                      - self.left.get_translation(plant_context))

    def set_opening(self, plant_context, q_open: float) -> None:
        """Set both fingers to per-finger opening ``q_open`` (m)."""
        self.left.set_translation(plant_context, -q_open)
        self.right.set_translation(plant_context, q_open)


def require_sap(physics: PhysicsSpec, what: str) -> None:
    """ScenarioError unless the plant's solver can run PD actuators and couplers."""
    if physics.discrete_contact_approximation not in SAP_APPROXIMATIONS:
        raise ScenarioError(
            f"physics.discrete_contact_approximation={physics.discrete_contact_approximation!r}:"
            f" {what} needs one of {', '.join(SAP_APPROXIMATIONS)} (SAP runs its "
            f"PD-controlled actuators and finger coupler)")


def add_wsg(plant: MultibodyPlant, scene_graph: SceneGraph, physics: PhysicsSpec,
            closing_force: float, gains: FingerGains | None = None, name: str = "wsg") -> Wsg:
    """Parse the WSG 50 into ``plant`` (before Finalize), not attached to anything.

    closing_force: N, the effort limit of each finger actuator.
    """
    gains = gains or FingerGains()
    if not (np.isfinite(closing_force) and closing_force > 0):
        raise ScenarioError(f"closing_force={closing_force}; expected a force > 0 (N)")
    resolve_url(SDF_URL)  # a missing drake_models is a ModelError naming the variable
    parser = make_parser(plant)
    parser.SetAutoRenaming(True)
    instance = parser.AddModels(url=SDF_URL)[0]
    plant.RenameModelInstance(instance, name)
    wsg = Wsg(plant, instance, plant.GetBodyByName("body", instance),
              plant.GetJointByName("left_finger_sliding_joint", instance),
              plant.GetJointByName("right_finger_sliding_joint", instance))
    assign_contact_properties(plant, scene_graph, physics, instance)
    for joint in (wsg.left, wsg.right):
        actuator = actuator_of(plant, joint)
        actuator.set_effort_limit(closing_force)
        actuator.set_controller_gains(PdControllerGains(p=gains.kp, d=gains.kd))
    plant.AddCouplerConstraint(joint0=wsg.left, joint1=wsg.right, gear_ratio=-1.0)
    return wsg


def actuator_of(plant: MultibodyPlant, joint) -> JointActuator:
    """The actuator on ``joint``, searched by index (per-instance lists are empty before
    Finalize)."""
    for i in range(plant.num_actuators()):
        actuator = plant.get_joint_actuator(JointActuatorIndex(i))
        if actuator.joint().index() == joint.index():
            return actuator
    raise ScenarioError(f"the model has no actuator on {joint.name()}")  # a model change


def assign_contact_properties(plant: MultibodyPlant, scene_graph: SceneGraph,
                              physics: PhysicsSpec, instance: ModelInstanceIndex) -> None:
    """Give every WSG collision geometry the scene's contact material (friction,
    dissipation, point stiffness from ``physics``).

    The palm and finger boxes are rigid hydroelastic (aluminium), touching the
    compliant objects through hydroelastic patches and the rigid bins through
    the point-contact fallback. The 1 mm fingertip spheres are what the SDF
    grips with: they stay point contacts, four per pad, which also makes a
    grasp about 3x cheaper to simulate than hydroelastic tip spheres. Under the
    strict "hydroelastic" model, which allows neither point contact nor
    rigid-rigid pairs, every gripper geometry is compliant instead.
    """
    strict = physics.contact_model == "hydroelastic"
    point_only = replace(physics, contact_model="point")
    inspector = scene_graph.model_inspector()
    for index in plant.GetBodyIndices(instance):
        for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(index)):
            shape = inspector.GetShape(geometry_id)
            if isinstance(shape, Sphere):
                props = proximity_properties(physics if strict else point_only, compliant=True,
                                             resolution_hint=shape.radius())
            else:
                props = proximity_properties(physics, compliant=strict)
            scene_graph.AssignRole(plant.get_source_id(), geometry_id, props,
                                   RoleAssign.kReplace)
