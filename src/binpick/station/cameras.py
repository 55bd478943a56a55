"""The camera rig: RgbdSensors rendered by RenderEngineVtk (headless), with camera bodies.

``add_camera_rig`` adds the cameras (welded bodies, which are also obstacles
for the planner, and one RgbdSensor each) to a plant that is not finalized
yet; ``CameraRig.capture`` renders one bin's cameras in a context.
"""

from __future__ import annotations

import logging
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

from binpick.errors import ScenarioError
from binpick.models.bins import station_bins
from binpick.models.register import proximity_properties
from binpick.spec import Scenario

log = logging.getLogger(__name__)

RENDERER = "binpick_vtk"
CAMERA_BODY_COLOR = np.array([0.15, 0.15, 0.18, 1.0])
# The body box sits this far behind the optical centre (m), so the camera never sees itself.
BODY_SETBACK = 0.005
# kg; the bodies are welded fixtures, so this only keeps their inertia valid.
CAMERA_BODY_MASS = 0.3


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
    check_rig_clear_of_bins(scenario)
    size = np.asarray(rig_spec.body_size, dtype=float)
    X_CBox = np.eye(4)
    X_CBox[2, 3] = -(BODY_SETBACK + 0.5 * size[2])
    return [(f"bin{b}_camera{i}", X_WC @ X_CBox, size)
            for b in rig_spec.bins for i, X_WC in enumerate(camera_poses_W(scenario, b))]


def add_camera_rig(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph,
                   scenario: Scenario, bins: tuple[int, ...] | None = None, *,
                   sensors: bool = True) -> CameraRig:
    """Add camera bodies (welded fixtures) and RgbdSensors for ``bins`` (default: the rig's).

    Call before ``plant.Finalize()``; the sensors are connected to SceneGraph's
    query port here. ``sensors=False`` adds the bodies only (a planning model).
    """
    rig_spec = scenario.perception.rig
    rig_spec.validate("perception.rig")
    check_rig_clear_of_bins(scenario)
    bins = rig_spec.bins if bins is None else tuple(bins)
    if sensors:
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
            inertia = SpatialInertia.SolidBoxWithMass(CAMERA_BODY_MASS, *body_size)
            body = plant.AddRigidBody(name, instance, inertia)
            plant.RegisterVisualGeometry(body, X_CBox, Box(*body_size), f"{name}_visual",
                                         CAMERA_BODY_COLOR)
            plant.RegisterCollisionGeometry(body, X_CBox, Box(*body_size),
                                            f"{name}_collision", props)
            plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform(X_WC))
            rig.X_WC[b].append(X_WC)
            rig.names[b].append(name)
            info = CameraInfo(cam.width, cam.height, cam.fov_y)
            rig.intrinsics[b].append(Intrinsics.from_camera_info(info))
            if not sensors:
                continue
            info = CameraInfo(cam.width, cam.height, cam.fov_y)
            core = RenderCameraCore(RENDERER, info, ClippingRange(0.5 * near, 1.5 * far),
                                    RigidTransform())
            sensor = builder.AddSystem(RgbdSensor(
                plant.GetBodyFrameIdOrThrow(body.index()), RigidTransform(),
                ColorRenderCamera(core), DepthRenderCamera(core, DepthRange(near, far))))
            sensor.set_name(name)
            builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
            rig.sensors[b].append(sensor)
    return rig


def check_rig_clear_of_bins(scenario: Scenario, path: str = "perception.rig") -> None:
    """Raise ScenarioError if a camera body (its bounding sphere) overlaps a bin's walls."""
    rig_spec = scenario.perception.rig
    bins = station_bins(scenario.scene.bin)
    half_body = 0.5 * float(np.linalg.norm(rig_spec.body_size))
    for b in rig_spec.bins:
        for i, cam in enumerate(rig_spec.cameras):
            p_W = bins[b].X_WB.multiply(np.asarray(cam.p_BC, float))
            for other in bins:
                p_B = other.to_bin_frame(p_W[None])[0]
                for piece in other.pieces():
                    gap = np.abs(p_B - piece.p_BP) - 0.5 * np.asarray(piece.size)
                    if np.all(gap < half_body):
                        raise ScenarioError(
                            f"{path}.cameras[{i}].p_BC={cam.p_BC}: the camera body at bin "
                            f"{b} overlaps {other.name}'s {piece.name}; expected a camera "
                            "outside the bin walls")
