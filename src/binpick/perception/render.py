"""A SceneState rendered by the station's cameras: one diagram per pile, reused as
objects leave it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from binpick.scene.state import SceneState
from binpick.spec import Scenario
from binpick.station.builder import StationBuilder
from binpick.station.cameras import CameraImage, CameraRig

# Where show_only parks objects that left the pile: out of every camera's view (m).
PARK_DEPTH, PARK_SPACING = -50.0, 1.0


@dataclass
class RenderedScene:
    """A built diagram with cameras and a context holding a SceneState's poses."""

    diagram: object
    context: object
    rig: CameraRig
    plant: MultibodyPlant
    build_seconds: float
    bodies: list = field(default_factory=list)  # the object bodies, in the state's order

    def capture(self, bin_index: int) -> list[CameraImage]:
        return self.rig.capture(self.context, bin_index)

    def show_only(self, indices, X_WO: np.ndarray) -> None:
        """Pose the objects ``indices`` (of the built state) at X_WO (K, 4, 4), m, in W,
        and park every other object out of the cameras' view, so that one built
        diagram serves a pile as objects leave it."""
        plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        shown = dict(zip(indices, np.asarray(X_WO, float)))
        for i, body in enumerate(self.bodies):
            X = shown.get(i)
            if X is None:  # far below the floor, each in its own spot
                X = np.eye(4)
                X[:3, 3] = (PARK_SPACING * i, 0.0, PARK_DEPTH)
            self.plant.SetFreeBodyPose(plant_context, body, RigidTransform(X))


def build_rendered_scene(state: SceneState, *, scenario: Scenario | None = None,
                         meshcat=None) -> RenderedScene:
    """Rebuild ``state``'s plant with the camera rig and set the object poses.

    ``scenario`` overrides the state's scenario (e.g. other cameras); its scene
    section must describe the same bins.
    """
    t0 = time.perf_counter()
    scenario = (scenario or state.scenario).validate()
    sb = StationBuilder(scenario)
    sb.add_objects(state.objects)
    sb.add_cameras()
    sb.finalize()
    if meshcat is not None:  # framed on the bin the scene is about
        sb.add_meshcat(meshcat, look_into=sb.bins[scenario.scene.bin_index])
    scene = sb.build()
    rig, diagram = scene.cameras, scene.diagram
    context = diagram.CreateDefaultContext()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    if scenario.scene.planar:
        q = np.asarray(state.q_planar, float).reshape(-1, 3)
        for joint, (x, z, theta) in zip(scene.planar_joints, q):
            joint.set_pose(plant_context, np.array([x, z]), float(theta))
    else:
        for body, X_WO in zip(scene.bodies, np.asarray(state.X_WO, float)):
            scene.plant.SetFreeBodyPose(plant_context, body, RigidTransform(X_WO))
    if meshcat is not None:
        diagram.ForcedPublish(context)
    return RenderedScene(diagram, context, rig, scene.plant, time.perf_counter() - t0,
                         scene.bodies)


def render_scene(state: SceneState, bin_index: int | None = None, *,
                 scenario: Scenario | None = None) -> list[CameraImage]:
    """Each camera's depth image, X_WC and intrinsics for ``state`` (default: its bin)."""
    rendered = build_rendered_scene(state, scenario=scenario)
    b = rendered.rig.scenario.scene.bin_index if bin_index is None else bin_index
    return rendered.capture(b)
