"""The one diagram builder: plant and scene graph, ground, bins, objects, cameras,
a gripper, Meshcat.

Every run that simulates or renders (scene settling, perception, grasp trials,
the equilibrium and contact demos) composes its diagram here, in this order:

    sb = StationBuilder(scenario)          # plant + scene graph, ground, both bins
    sb.add_objects(objects)                # free bodies (or planar-jointed)
    sb.add_cameras()                       # optional: the RGB-D rig
    sb.add_floating_gripper(force)         # optional: the floating WSG 50
    sb.finalize()                          # plant.Finalize()
    ...                                    # the caller adds its controllers
    sb.add_meshcat(meshcat)                # optional, after finalize
    station = sb.build()

The order of additions fixes the plant's body order, so it is the same for
every caller and a run repeats bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, PlanarJoint, RigidBody
from pydrake.planning import RobotDiagramBuilder
from pydrake.systems.framework import DiagramBuilder

from binpick.errors import ScenarioError
from binpick.models.bins import BinGeometry, station_bins
from binpick.models.objects import ObjectSpec
from binpick.models.register import add_bin, add_ground, add_object
from binpick.spec import Scenario
from binpick.station.cameras import CameraRig, add_camera_rig
from binpick.station.floating_gripper import GripperRig, RigGains, add_floating_wsg
from binpick.station.iiwa import Arm, add_iiwa_with_wsg
from binpick.station.meshcat import add_contact_visualizer, add_visualizer, look_into_bin
from binpick.station.physics import add_plant, plant_config


@dataclass
class Station:
    """A built diagram and handles into it.

    bins: both station bins (registered in the plant unless built with bins=False).
    bodies: the object bodies, in the order of the objects given.
    planar_joints: one per object in a planar scene, else empty.
    cameras, gripper, arm: None unless added.
    """

    diagram: object
    plant: MultibodyPlant
    scene_graph: SceneGraph
    bins: tuple[BinGeometry, BinGeometry]
    bodies: list[RigidBody]
    planar_joints: list[PlanarJoint]
    cameras: CameraRig | None = None
    gripper: GripperRig | None = None
    arm: Arm | None = None


def planar_frame_pose(bin_: BinGeometry) -> RigidTransform:
    """X_WF for the plane of planar scenes: F's x, y are B's x, z (F's z is -y_B)."""
    return bin_.X_WB.multiply(RigidTransform(RollPitchYaw(math.pi / 2, 0.0, 0.0), np.zeros(3)))


class StationBuilder:
    """Composes a station diagram step by step (see the module docstring)."""

    def __init__(self, scenario: Scenario, *, bins: bool = True, ground: bool = True,
                 robot_diagram: bool = False):
        """robot_diagram: build a ``pydrake.planning.RobotDiagram`` (what IK and the
        collision checker take) instead of a plain Diagram."""
        self.scenario = scenario
        self._robot_builder = None
        if robot_diagram:
            self._robot_builder = RobotDiagramBuilder(scenario.physics.time_step)
            self.builder = self._robot_builder.builder()
            self.plant = self._robot_builder.plant()
            self.scene_graph = self._robot_builder.scene_graph()
            ApplyMultibodyPlantConfig(plant_config(scenario.physics), self.plant)
        else:
            self.builder = DiagramBuilder()
            self.plant, self.scene_graph = add_plant(self.builder, scenario.physics)
        self.bins = station_bins(scenario.scene.bin)
        if ground:
            add_ground(self.plant, scenario.physics, -scenario.scene.bin.floor_thickness)
        if bins:
            for b in self.bins:
                add_bin(self.plant, b, scenario.physics)
        self.bodies: list[RigidBody] = []
        self.planar_joints: list[PlanarJoint] = []
        self.cameras: CameraRig | None = None
        self.gripper: GripperRig | None = None
        self.arm: Arm | None = None

    @property
    def receiving_bin(self) -> BinGeometry:
        return self.bins[self.scenario.scene.bin_index]

    def add_objects(self, objects: list[ObjectSpec], *, names: list[str] | None = None,
                    planar: bool | None = None) -> list[RigidBody]:
        """Free bodies for ``objects`` (named ``object<i>_<name>`` unless ``names`` are
        given); in a planar scene (default: the scenario's) each gets a PlanarJoint in
        the receiving bin's xz plane."""
        physics = self.scenario.physics
        planar = self.scenario.scene.planar if planar is None else planar
        start = len(self.bodies)
        if names is None:
            names = [f"object{start + i:02d}_{o.name}" for i, o in enumerate(objects)]
        bodies = [add_object(self.plant, o, physics, n, free=not planar)
                  for o, n in zip(objects, names)]
        if planar:
            F = self.plant.AddFrame(FixedOffsetFrame(
                "planar_frame", self.plant.world_frame(), planar_frame_pose(self.receiving_bin)))
            damping = np.array([0.0, 0.0, physics.angular_damping])  # (x, y, theta)
            self.planar_joints += [
                self.plant.AddJoint(PlanarJoint(f"planar{start + i:02d}", F, b.body_frame(),
                                                damping))
                for i, b in enumerate(bodies)]
        self.bodies += bodies
        return bodies

    def add_fixed_object(self, spec: ObjectSpec, name: str, X_WO: RigidTransform) -> RigidBody:
        """A body welded to the world at ``X_WO`` (a fixture, not one of ``bodies``)."""
        body = add_object(self.plant, spec, self.scenario.physics, name, free=False)
        self.plant.WeldFrames(self.plant.world_frame(), body.body_frame(), X_WO)
        return body

    def add_cameras(self, bins: tuple[int, ...] | None = None, *,
                    sensors: bool = True) -> CameraRig:
        """The RGB-D rig of ``bins`` (default: the scenario's rig bins): the camera bodies
        and, unless ``sensors=False`` (a planning model), their RgbdSensors."""
        self.cameras = add_camera_rig(self.builder, self.plant, self.scene_graph,
                                      self.scenario, bins, sensors=sensors)
        return self.cameras

    def add_floating_gripper(self, closing_force: float,
                             gains: RigGains | None = None) -> GripperRig:
        """The WSG 50 on its actuated 6-DoF base (see station.floating_gripper)."""
        self.gripper = add_floating_wsg(self.plant, self.scene_graph, self.scenario.physics,
                                        closing_force, gains)
        return self.gripper

    def add_arm(self) -> Arm:
        """The iiwa7 at the world origin with the WSG 50 in its hand (see station.iiwa)."""
        self.arm = add_iiwa_with_wsg(self.plant, self.scene_graph, self.scenario.physics,
                                     self.scenario.station.arm,
                                     self.scenario.execution.closing_force)
        return self.arm

    def finalize(self) -> None:
        self.plant.Finalize()

    def add_meshcat(self, meshcat, *, contact_arrows: float | None = None,
                    look_into: BinGeometry | None = None) -> None:
        """Draw the station in ``meshcat`` (after finalize); ``contact_arrows``: N per metre
        of drawn contact-force arrow (None: no contact arrows)."""
        if not self.plant.is_finalized():
            raise ScenarioError("add_meshcat needs a finalized plant; call finalize() first")
        add_visualizer(self.builder, self.scene_graph, meshcat)
        if contact_arrows is not None:
            add_contact_visualizer(self.builder, self.plant, meshcat,
                                   newtons_per_meter=contact_arrows)
        if look_into is not None:
            look_into_bin(meshcat, look_into)

    def build(self) -> Station:
        if not self.plant.is_finalized():
            self.finalize()
        diagram = (self._robot_builder.Build() if self._robot_builder is not None
                   else self.builder.Build())
        return Station(diagram, self.plant, self.scene_graph, self.bins,
                       self.bodies, self.planar_joints, self.cameras, self.gripper, self.arm)
