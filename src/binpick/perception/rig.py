"""The camera rig: RgbdSensors rendered by RenderEngineVtk (headless), with camera bodies.

``add_camera_rig`` adds the cameras to a builder whose plant is not finalized
yet (the grasp-execution station reuses it); ``render_scene`` renders a
SceneState once and returns each camera's depth image, pose and intrinsics.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Box,
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from binpick.config import Scenario
from binpick.errors import ScenarioError
from binpick.models.bins import station_bins
from binpick.models.register import proximity_properties

log = logging.getLogger(__name__)

RENDERER = "binpick_vtk"
CAMERA_BODY_COLOR = np.array([0.15, 0.15, 0.18, 1.0])
# The body box sits this far behind the optical centre (m), so the camera never sees itself.
BODY_SETBACK = 0.005


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics, pixels: u = fx x/z + cx, v = fy y/z + cy (x right, y down)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_camera_info(cls, info: CameraInfo) -> Intrinsics:
        return cls(info.width(), info.height(), info.focal_x(), info.focal_y(),
                   info.center_x(), info.center_y())

    def camera_info(self) -> CameraInfo:
        return CameraInfo(self.width, self.height, self.fx, self.fy, self.cx, self.cy)


@dataclass(frozen=True)
class CameraImage:
    """One camera's capture.

    depth: (H, W) float32, m along the optical axis; inf = too far, 0 = too close.
    X_WC: (4, 4) pose of camera frame C in W. camera: index within its bin's rig.
    """

    depth: np.ndarray
    X_WC: np.ndarray
    intrinsics: Intrinsics
    name: str
    camera: int
    depth_range: tuple[float, float]

    @property
    def p_WC(self) -> np.ndarray:
        return self.X_WC[:3, 3]


@dataclass
class CameraRig:
    """Handles into a diagram's cameras, grouped by bin index."""

    scenario: Scenario
    sensors: dict[int, list[RgbdSensor]]
    X_WC: dict[int, list[np.ndarray]]
    intrinsics: dict[int, list[Intrinsics]]
    names: dict[int, list[str]]

    def capture(self, root_context, bin_index: int) -> list[CameraImage]:
        """Render every camera of bin ``bin_index`` in ``root_context``'s state."""
        if bin_index not in self.sensors:
            raise ScenarioError(f"bin_index={bin_index} has no cameras; expected one of "
                                f"{sorted(self.sensors)} (perception.rig.bins)")
        depth_range = self.scenario.perception.rig.depth_range
        images = []
        for i, sensor in enumerate(self.sensors[bin_index]):
            context = sensor.GetMyContextFromRoot(root_context)
            image = sensor.depth_image_32F_output_port().Eval(context)
            depth = np.array(image.data, dtype=np.float32, copy=True)[:, :, 0]
            images.append(CameraImage(depth, self.X_WC[bin_index][i].copy(),
                                      self.intrinsics[bin_index][i],
                                      self.names[bin_index][i], i, depth_range))
        return images


# Where show_only parks objects that left the pile: out of every camera's view (m).
PARK_DEPTH, PARK_SPACING = -50.0, 1.0


class _IgnoreKtx2Warning(logging.Filter):
    """Drops VTK's notice that drake_models' glTFs name a KTX2 texture extension.

    VTK falls back to the PNG textures those files also carry, so the notice is
    noise that would otherwise print once per rendered YCB object.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        return "KHR_texture_basisu" not in record.getMessage()


_KTX2_FILTER = _IgnoreKtx2Warning()


def ensure_renderer(scene_graph) -> str:
    """Add the headless VTK renderer to ``scene_graph`` once; returns its name."""
    drake_log = logging.getLogger("drake")
    if _KTX2_FILTER not in drake_log.filters:
        drake_log.addFilter(_KTX2_FILTER)
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    return RENDERER


def camera_poses_W(scenario: Scenario, bin_index: int) -> list[np.ndarray]:
    """(4, 4) X_WC of each camera of bin ``bin_index``."""
    X_WB = station_bins(scenario.scene.bin)[bin_index].X_WB.GetAsMatrix4()
    return [X_WB @ cam.X_BC() for cam in scenario.perception.rig.cameras]


def camera_body_boxes(scenario: Scenario) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, X_WBox (4, 4), full size (3,) m) of every camera body of the rig's bins.

    The box lies behind the lens plane: its centre is at -z of C (C looks along +z).
    """
    rig_spec = scenario.perception.rig
    size = np.asarray(rig_spec.body_size, dtype=float)
    X_CBox = np.eye(4)
    X_CBox[2, 3] = -(BODY_SETBACK + 0.5 * size[2])
    return [(f"bin{b}_camera{i}", X_WC @ X_CBox, size)
            for b in rig_spec.bins for i, X_WC in enumerate(camera_poses_W(scenario, b))]


def add_camera_rig(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph,
                   scenario: Scenario, bins: tuple[int, ...] | None = None) -> CameraRig:
    """Add camera bodies (welded fixtures) and RgbdSensors for ``bins`` (default: the rig's).

    Call before ``plant.Finalize()``; the sensors are connected to SceneGraph's
    query port here.
    """
    rig_spec = scenario.perception.rig
    rig_spec.validate("perception.rig", scenario.scene)
    bins = rig_spec.bins if bins is None else tuple(bins)
    ensure_renderer(scene_graph)
    near, far = rig_spec.depth_range
    instance = plant.AddModelInstance("camera_rig")
    props = proximity_properties(scenario.physics, compliant=False)
    body_size = np.asarray(rig_spec.body_size)
    # The box lies behind the lens plane: centre at -z (C looks along +z).
    X_CBox = RigidTransform(np.array([0.0, 0.0, -(BODY_SETBACK + 0.5 * body_size[2])]))
    rig = CameraRig(scenario, {}, {}, {}, {})
    for b in bins:
        rig.sensors[b], rig.X_WC[b], rig.intrinsics[b], rig.names[b] = [], [], [], []
        for i, (cam, X_WC) in enumerate(zip(rig_spec.cameras, camera_poses_W(scenario, b))):
            name = f"bin{b}_camera{i}"
            body = plant.AddRigidBody(name, instance,
                                      SpatialInertia.SolidBoxWithMass(0.3, *body_size))
            plant.RegisterVisualGeometry(body, X_CBox, Box(*body_size), f"{name}_visual",
                                         CAMERA_BODY_COLOR)
            plant.RegisterCollisionGeometry(body, X_CBox, Box(*body_size),
                                            f"{name}_collision", props)
            plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform(X_WC))
            info = CameraInfo(cam.width, cam.height, cam.fov_y)
            core = RenderCameraCore(RENDERER, info, ClippingRange(0.5 * near, 1.5 * far),
                                    RigidTransform())
            sensor = builder.AddSystem(RgbdSensor(
                plant.GetBodyFrameIdOrThrow(body.index()), RigidTransform(),
                ColorRenderCamera(core), DepthRenderCamera(core, DepthRange(near, far))))
            sensor.set_name(name)
            builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
            rig.sensors[b].append(sensor)
            rig.X_WC[b].append(X_WC)
            rig.intrinsics[b].append(Intrinsics.from_camera_info(info))
            rig.names[b].append(name)
    return rig


@dataclass
class RenderedScene:
    """A built diagram with cameras and a context holding a SceneState's poses."""

    diagram: object
    context: object
    rig: CameraRig
    plant: MultibodyPlant
    build_seconds: float
    bodies: list = None  # the object bodies, in the built state's order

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


def build_rendered_scene(state, *, scenario: Scenario | None = None,
                         meshcat=None) -> RenderedScene:
    """Rebuild ``state``'s plant with the camera rig and set the object poses.

    ``scenario`` overrides the state's scenario (e.g. other cameras); its scene
    section must describe the same bins.
    """
    from binpick.scene.drop import build_scene_plant

    t0 = time.perf_counter()
    scenario = (scenario or state.scenario).validate()
    builder = DiagramBuilder()
    scene = build_scene_plant(scenario, state.objects, finalize=False, builder=builder)
    rig = add_camera_rig(builder, scene.plant, scene.scene_graph, scenario)
    scene.plant.Finalize()
    if meshcat is not None:
        from binpick.viz.meshcat import add_visualizer

        add_visualizer(builder, scene.scene_graph, meshcat)
    diagram = builder.Build()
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


def render_scene(state, bin_index: int | None = None, *,
                 scenario: Scenario | None = None) -> list[CameraImage]:
    """Each camera's depth image, X_WC and intrinsics for ``state`` (default: its bin)."""
    rendered = build_rendered_scene(state, scenario=scenario)
    b = rendered.rig.scenario.scene.bin_index if bin_index is None else bin_index
    return rendered.capture(b)
