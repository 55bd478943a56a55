"""Registering library objects and bins with a MultibodyPlant.

Objects get compliant hydroelastic collision geometry (with point-contact
properties too, for the fallback and the point model); bins are rigid
hydroelastic. Contact parameters all come from the scenario's PhysicsSpec.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    GeometryInstance,
    IllustrationProperties,
    Mesh,
    PerceptionProperties,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    QuaternionFloatingJoint,
    RigidBody,
    RotationalInertia,
    SpatialInertia,
)

from binpick.models.bins import BinGeometry
from binpick.models.camera_mesh import camera_mesh
from binpick.models.objects import ObjectSpec
from binpick.models.resolve import resolve_url
from binpick.spec import PhysicsSpec

BIN_COLOR = np.array([0.55, 0.6, 0.65, 1.0])
GROUND_SIZE = (4.0, 4.0, 0.1)  # m
CORNER_RADIUS = 1e-4  # m, point-contact spheres on a shape's corner points (boxes, rims)
HYDRO_CHORD_TOLERANCE = 5e-4  # m, the compliant mesh's chordal error (Geometry.hydro_resolution)


def proximity_properties(physics: PhysicsSpec, compliant: bool, resolution_hint: float = 0.02,
                         modulus: float | None = None,
                         friction: float | None = None) -> ProximityProperties:
    """Contact properties from ``physics``: compliant (objects) or rigid (bins, fixtures).

    modulus: Pa, overrides physics.hydroelastic_modulus for a compliant geometry;
    friction: overrides both Coulomb coefficients.
    """
    props = ProximityProperties()
    friction = (CoulombFriction(physics.static_friction, physics.dynamic_friction)
                if friction is None else CoulombFriction(friction, friction))
    AddContactMaterial(dissipation=physics.hunt_crossley_dissipation,
                       point_stiffness=physics.point_stiffness, friction=friction,
                       properties=props)
    props.AddProperty("material", "relaxation_time", physics.relaxation_time)
    if physics.contact_model != "point":
        if compliant:
            AddCompliantHydroelasticProperties(
                resolution_hint, modulus or physics.hydroelastic_modulus, props)
        else:
            AddRigidHydroelasticProperties(resolution_hint, props)
    return props


def add_object(plant: MultibodyPlant, spec: ObjectSpec, physics: PhysicsSpec,
               instance_name: str, free: bool = True) -> RigidBody:
    """Add ``spec`` as a rigid body in its own model instance; returns the body.

    With ``free`` the body gets a 6-DoF floating joint to the world whose angular
    damping (physics.angular_damping) stands in for rolling resistance, which
    rigid-body contact lacks: without it a sphere on a flat floor rolls forever.
    """
    instance = plant.AddModelInstance(instance_name)
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = spec.inertia
    I_Cm = RotationalInertia(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
    M_OCm = SpatialInertia.MakeFromCentralInertia(spec.mass, np.array(spec.p_OCm), I_Cm)
    body = plant.AddRigidBody(spec.name, instance, M_OCm)
    for i, shape in enumerate(spec.collision):
        X_OS = RigidTransform(RollPitchYaw(*shape.rpy_OS), np.array(shape.p_OS))
        props = proximity_properties(
            physics, compliant=True, resolution_hint=shape.hydro_resolution(HYDRO_CHORD_TOLERANCE),
            modulus=spec.hydroelastic_modulus, friction=spec.friction)
        plant.RegisterCollisionGeometry(body, X_OS, shape.drake_shape(), f"collision{i}", props)
        if physics.contact_model == "point":
            _add_corner_points(plant, body, X_OS, shape.corner_points(), physics,
                               f"collision{i}")
        if spec.visual is None:
            plant.RegisterVisualGeometry(body, X_OS, shape.drake_shape(), f"visual{i}",
                                         np.array(spec.color))
    if spec.visual is not None:
        X_OV = RigidTransform(RollPitchYaw(*spec.visual.rpy_OV), np.array(spec.visual.p_OV))
        path = resolve_url(spec.visual.url)
        # No colour: the glTF brings its own materials, and Drake warns if we override them.
        visual = GeometryInstance(X_OV, Mesh(str(path)), "visual")
        visual.set_illustration_properties(IllustrationProperties())
        plant.RegisterVisualGeometry(body, visual)
        seen = GeometryInstance(X_OV, camera_mesh(path), "camera_visual")  # far fewer triangles
        seen.set_perception_properties(PerceptionProperties())
        plant.RegisterVisualGeometry(body, seen)
    if free:
        plant.AddJoint(QuaternionFloatingJoint(f"{instance_name}_free", plant.world_frame(),
                                               body.body_frame(), physics.angular_damping, 0.0))
    return body


def _add_corner_points(plant, body, X_OS, corners_S, physics: PhysicsSpec, name: str) -> None:
    """Tiny rigid spheres at a shape's corner points corners_S (K, 3) in S, for point
    contact only: it reports one deepest point per pair, so a box or a cylinder resting
    on a face would rock and sink without a support polygon."""
    if not len(corners_S):
        return
    props = proximity_properties(physics, compliant=False)
    for k, p_SC in enumerate(corners_S):
        X_OC = X_OS.multiply(RigidTransform(p_SC))
        plant.RegisterCollisionGeometry(body, X_OC, Sphere(CORNER_RADIUS), f"{name}_corner{k}",
                                        props)


def add_ground(plant: MultibodyPlant, physics: PhysicsSpec, z: float) -> None:
    """The floor the bins stand on: a rigid slab whose top face is at height ``z`` (m).

    A box rather than a HalfSpace, which Drake's deformable contact warns about, on a
    body welded to the world rather than on the world body: Drake 1.51 crashes when a
    joint is locked (``scene.sleep``) while something touches world-body geometry.
    """
    body = plant.AddRigidBody("ground", SpatialInertia.SolidBoxWithMass(
        1.0, *GROUND_SIZE))
    plant.WeldFrames(plant.world_frame(), body.body_frame(),
                     RigidTransform(np.array([0.0, 0.0, z - 0.5 * GROUND_SIZE[2]])))
    props = proximity_properties(physics, compliant=False)
    plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*GROUND_SIZE), "ground", props)


def add_bin(plant: MultibodyPlant, bin_: BinGeometry, physics: PhysicsSpec) -> RigidBody:
    """Weld ``bin_`` to the world: a floor and four rigid walls."""
    instance = plant.AddModelInstance(bin_.name)
    body = plant.AddRigidBody(f"{bin_.name}_body", instance,
                              SpatialInertia.SolidBoxWithMass(10.0, 0.1, 0.1, 0.1))
    props = proximity_properties(physics, compliant=False)
    for piece in bin_.pieces():
        X_BP = RigidTransform(np.array(piece.p_BP))
        plant.RegisterCollisionGeometry(body, X_BP, Box(*piece.size), piece.name, props)
        plant.RegisterVisualGeometry(body, X_BP, Box(*piece.size), piece.name, BIN_COLOR)
    plant.WeldFrames(plant.world_frame(), body.body_frame(), bin_.X_WB)
    return body


def free_joint(plant: MultibodyPlant, body: RigidBody):
    """The joint that moves ``body`` (its 6-DoF free joint for objects).

    Objects get an explicit QuaternionFloatingJoint (for its damping), so
    Drake's floating-base accessors (floating_positions_start) do not apply;
    position_start() of this joint has the same layout (qw, qx, qy, qz, x, y, z).
    """
    for index in plant.GetJointIndices(body.model_instance()):
        joint = plant.get_joint(index)
        if joint.child_body().index() == body.index():
            return joint
    raise LookupError(f"body {body.name()} has no inboard joint")
