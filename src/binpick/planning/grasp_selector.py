"""Grasp selection as a Drake System, one per bin (pull architecture).

The system reads its bin's depth images and outputs the ranked grasps, and
computes them only when the task planner evaluates the output port (then the
cameras render). A second output, the bin's surface (its cropped points, no
normals and no grasps), tells the planner how high the pile stands where it
places an object. Its random draws come from a Generator seeded from the
scenario seed, the stream, the bin and the attempt number (an input from the
planner), so the output is a pure function of the Context.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from binpick.grasping.boxes import BoxSet, OrientedBox
from binpick.grasping.cost import GraspScene
from binpick.grasping.hand_geometry import held_span
from binpick.grasping.scoring import plan_grasp
from binpick.models.bins import BinGeometry
from binpick.perception.crop import crop_mask
from binpick.perception.depth import back_project
from binpick.perception.noise import add_depth_noise
from binpick.perception.pipeline import bin_crop_box, process_images
from binpick.seeds import Stream, generator
from binpick.spec import GraspConfig, Scenario
from binpick.station.cameras import CameraImage, CameraRig


@dataclass(frozen=True)
class GraspSelection:
    """One bin's ranked grasps.

    status: the grasp planner's status (or the cloud's, when it is empty).
    X_WG: (K, 4, 4) top-K grasp poses, best first; cost: (K,); terms: (K,) each grasp's
        cost breakdown for the records (``CandidateCosts.record``), its tier included.
    n_points: points in the processed cloud. xyz, normals: (N, 3) the cloud, in W.
    plan_s: wall seconds of perception plus grasp selection.
    """

    bin_index: int
    status: str
    X_WG: np.ndarray
    cost: np.ndarray
    terms: tuple[dict[str, float], ...]
    n_points: int
    xyz: np.ndarray
    normals: np.ndarray
    plan_s: float

    @property
    def tier(self) -> np.ndarray:
        """(K,) int, 0 if a grasp passed every post-check, else its demotion tier."""
        return np.array([t["demoted"] for t in self.terms], dtype=int)

    @property
    def ok(self) -> bool:
        return len(self.X_WG) > 0

    def held_spans(self, index: np.ndarray, config: GraspConfig) -> np.ndarray:
        """(M, 2) m: how far the object each grasp of ``index`` would hold reaches each way
        along its pads' width axis z_G (``hand_geometry.held_span``, on this cloud)."""
        index = np.asarray(index, int)
        if not len(index):
            return np.zeros((0, 2))
        scene = GraspScene(np.asarray(self.xyz, float), np.asarray(self.normals, float),
                           BoxSet.of([]))
        widths = np.array([self.terms[k]["width"] for k in index], float)
        return np.column_stack(held_span(self.X_WG[index], widths, scene, config))

    @staticmethod
    def empty(bin_index: int = 0) -> GraspSelection:
        return GraspSelection(bin_index, "not_evaluated", np.zeros((0, 4, 4)), np.zeros(0), (),
                              0, np.zeros((0, 3)), np.zeros((0, 3)), 0.0)


# Every SURFACE_STRIDE-th pixel of every SURFACE_STRIDE-th row becomes a surface point:
# 1 cm apart at the bin, enough for the height of a pile, and 16x fewer than a cloud.
SURFACE_STRIDE = 4


@dataclass(frozen=True)
class BinSurface:
    """What a bin's cameras see of its pile: xyz (N, 3) m in W, the points inside the
    crop box (which leaves out the floor); floor_z, m, the floor's top face in W."""

    bin_index: int
    xyz: np.ndarray
    floor_z: float

    def top_near(self, p_W: np.ndarray, radius: float) -> float:
        """m, z in W of the highest point within ``radius`` (horizontally) of ``p_W``, or
        of the floor where none is."""
        p = np.asarray(p_W, float)
        near = np.hypot(self.xyz[:, 0] - p[0], self.xyz[:, 1] - p[1]) <= radius
        return float(max(self.floor_z, np.max(self.xyz[near, 2], initial=-np.inf)))

    @staticmethod
    def empty(bin_index: int = 0, floor_z: float = 0.0) -> BinSurface:
        return BinSurface(bin_index, np.zeros((0, 3)), floor_z)


class GraspSelector(LeafSystem):
    """Inputs: ``depth_<i>`` (ImageDepth32F) for each camera of the bin, ``attempt`` (1,).
    Outputs: ``grasps`` (GraspSelection), ``surface`` (BinSurface)."""

    def __init__(self, scenario: Scenario, bin_index: int, rig: CameraRig,
                 bins: tuple[BinGeometry, BinGeometry], obstacles: list[OrientedBox]):
        super().__init__()
        self.scenario, self.bin_index = scenario, bin_index
        self._bins, self._obstacles = bins, obstacles
        self._X_WC = [np.asarray(X, float) for X in rig.X_WC[bin_index]]
        self._intrinsics = rig.intrinsics[bin_index]
        self._names = rig.names[bin_index]
        self._crop = bin_crop_box(scenario, bin_index)
        self._floor_z = float(bins[bin_index].p_WB[2])
        self._depth_ports = [
            self.DeclareAbstractInputPort(f"depth_{i}", AbstractValue.Make(ImageDepth32F()))
            for i in range(len(self._X_WC))]
        self._attempt = self.DeclareVectorInputPort("attempt", BasicVector(1))
        self.DeclareAbstractOutputPort(
            "grasps", lambda: AbstractValue.Make(GraspSelection.empty(bin_index)), self._calc)
        self.DeclareAbstractOutputPort(
            "surface", lambda: AbstractValue.Make(BinSurface.empty(bin_index, self._floor_z)),
            self._calc_surface)

    def _images(self, context) -> list[CameraImage]:
        depth_range = self.scenario.perception.rig.depth_range
        images = []
        for i, port in enumerate(self._depth_ports):
            depth = np.array(port.Eval(context).data, dtype=np.float32, copy=True)[:, :, 0]
            images.append(CameraImage(depth, self._X_WC[i].copy(), self._intrinsics[i],
                                      self._names[i], i, depth_range))
        return images

    def _calc_surface(self, context, output) -> None:
        noise = self.scenario.perception.noise
        attempt = int(round(self._attempt.Eval(context)[0]))
        rng = generator(self.scenario.seed, Stream.STATION_NOISE, self.bin_index, attempt, 1)
        points = []
        for image in self._images(context):
            depth = add_depth_noise(image.depth, noise, rng) if noise.enabled else None
            p_W = back_project(image, depth, SURFACE_STRIDE).p_W
            points.append(p_W[crop_mask(p_W, *self._crop)])
        output.set_value(BinSurface(self.bin_index, np.concatenate(points).reshape(-1, 3),
                                    self._floor_z))

    def _calc(self, context, output) -> None:
        t0 = time.perf_counter()
        attempt = int(round(self._attempt.Eval(context)[0]))
        images = self._images(context)
        seed = self.scenario.seed
        perception = process_images(
            images, self.scenario.perception, self._crop,
            generator(seed, Stream.STATION_NOISE, self.bin_index, attempt))
        cloud = perception.cloud
        plan = plan_grasp(cloud, self.scenario.grasp,
                          generator(seed, Stream.STATION_GRASP, self.bin_index, attempt),
                          bins=self._bins, obstacles=self._obstacles)
        top = plan.top
        terms = tuple(top.record(k) for k in range(len(top)))
        output.set_value(GraspSelection(
            self.bin_index, str(plan.status), np.asarray(top.X_WG, float).reshape(-1, 4, 4),
            np.asarray(top.total, float), terms, len(cloud), np.asarray(cloud.xyz),
            np.asarray(cloud.normals), time.perf_counter() - t0))
