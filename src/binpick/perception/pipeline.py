"""The perception pipeline: per camera crop -> normals toward the camera, then merge -> voxels.

The order matters: normals are estimated on each camera's full-resolution
cloud (before merging, so neighbourhoods never mix views, and before
down-sampling, so they use every return), and each is flipped toward the
camera that saw it.

For speed each camera stays an image until its normals are done: every pixel
is back-projected into a reused point image (rays cached per camera), the crop
is a pixel mask, and the depth-image normals are computed at the masked pixels
only, from neighbours inside the crop (at full resolution, whatever the pixel
stride), as the kNN normals are. Only the cropped points become a list.
The raw per-camera clouds and the merged cloud are made on demand for
inspection; the down-sample reads the per-camera clouds directly.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from binpick.errors import ScenarioError
from binpick.models.bins import station_bins
from binpick.perception.cloud import CloudStatus, ProcessedCloud
from binpick.perception.crop import crop_box_W, crop_mask_image
from binpick.perception.depth import DepthImage, back_project, back_project_image, stride_mask
from binpick.perception.downsample import merge, voxel_downsample_clouds
from binpick.perception.image_normals import image_normals
from binpick.perception.knn_normals import pca_normals
from binpick.perception.noise import add_depth_noise
from binpick.perception.normals import NormalEstimate
from binpick.perception.render import RenderedScene, build_rendered_scene
from binpick.perception.scratch import scratch
from binpick.seeds import Stream
from binpick.spec import Scenario
from binpick.spec.perception import NormalSpec, PerceptionSpec
from binpick.station.cameras import CameraImage

log = logging.getLogger(__name__)

# The scenario seed's stream for sensor noise (scene generation uses 0 and 1).
STAGES = ("noise", "back_project", "crop", "normals", "merge", "downsample")


@dataclass
class CameraStage:
    """One camera's intermediate results, in W.

    cropped: (M, 3) the points inside the crop box; cloud: the cropped points with
    normals (points without a normal removed). raw: (N, 3) every valid return,
    back-projected again from ``image`` and ``depth`` on first access (the pipeline
    itself never needs it). n_raw: N. nonfinite, out_of_range: depths dropped;
    no_normal: cropped points dropped.
    """

    name: str
    camera: int
    X_WC: np.ndarray
    cropped: np.ndarray
    cloud: ProcessedCloud
    n_raw: int = 0
    nonfinite: int = 0
    out_of_range: int = 0
    no_normal: int = 0
    image: CameraImage | None = field(default=None, repr=False)
    depth: np.ndarray | None = field(default=None, repr=False)
    pixel_stride: int = 1

    @cached_property
    def raw(self) -> np.ndarray:
        if self.image is None:
            return np.zeros((0, 3))
        return back_project(self.image, self.depth, self.pixel_stride).p_W


@dataclass
class PipelineResult:
    """The processed cloud plus every intermediate stage and per-stage wall times (ms).

    "merge" times only the status check: the merged cloud is made on demand.
    """

    cloud: ProcessedCloud
    cameras: list[CameraStage]
    crop_box: tuple[np.ndarray, np.ndarray]
    timings_ms: dict[str, float] = field(default_factory=dict)
    render_ms: float = 0.0
    merge_status: CloudStatus = CloudStatus.OK

    @cached_property
    def merged(self) -> ProcessedCloud:
        """The per-camera clouds merged (made on first access; the down-sample reads the
        per-camera clouds directly)."""
        return merge([s.cloud for s in self.cameras], self.merge_status)

    @property
    def status(self) -> CloudStatus:
        return self.cloud.status

    @property
    def processing_ms(self) -> float:
        return float(sum(self.timings_ms.values()))


def estimate_normals(depth_image: DepthImage, keep: np.ndarray, inside: np.ndarray,
                     cropped: np.ndarray, image: CameraImage, spec: NormalSpec) -> NormalEstimate:
    """Normals in W of the pixels ``keep`` (H, W) of ``depth_image``, whose points are
    ``cropped`` (N, 3) in row-major pixel order, from the neighbours ``inside`` the crop."""
    if spec.method == "pca":
        return pca_normals(cropped, image.p_WC, k=spec.k, radius=spec.radius)
    return image_normals(depth_image.points, keep, spec.window, spec.depth_jump, inside,
                         spec.ball_radius if spec.neighbourhood == "ball" else None)


def process_images(images: Sequence[CameraImage], spec: PerceptionSpec,
                   crop_box: tuple[np.ndarray, np.ndarray],
                   rng: np.random.Generator | None = None) -> PipelineResult:
    """Run the pipeline on one bin's camera images.

    crop_box: (lower, upper) m in W. rng: required when ``spec.noise.enabled`` (there is
    no hidden default stream). An empty result is a status on the cloud plus a logged
    warning, never an exception.
    """
    if spec.noise.enabled and rng is None:
        raise ScenarioError("perception.noise.enabled=True needs an explicit rng "
                            "(e.g. scenario.rng(Stream.PERCEPTION_NOISE))")
    lower, upper = (np.asarray(v, float) for v in crop_box)
    t = dict.fromkeys(STAGES, 0.0)
    stages: list[CameraStage] = []
    for image in images:
        t0 = time.perf_counter()
        depth = add_depth_noise(image.depth, spec.noise, rng) if spec.noise.enabled \
            else image.depth
        t1 = time.perf_counter()
        # The point image is a work array: only the cropped points are kept.
        dimg = back_project_image(image, depth, scratch("P_W", (3, *image.depth.shape)))
        t2 = time.perf_counter()
        # The crop in image space: the normals are wanted at these pixels only, and
        # computed from the cropped pixels only (at full resolution).
        inside = crop_mask_image(dimg.points.P_F, dimg.points.valid, lower, upper)
        keep = stride_mask(inside, spec.pixel_stride)
        cropped, _ = dimg.select(keep)
        t3 = time.perf_counter()
        est = estimate_normals(dimg, keep, inside, cropped, image, spec.normals)
        ok = est.ok
        n_ok = int(np.count_nonzero(ok))
        if n_ok == len(ok):
            cloud = ProcessedCloud(cropped, est.normals, est.curvature,
                                   np.full(n_ok, image.camera))
        else:
            cloud = ProcessedCloud(_rows(cropped, ok), _rows(est.normals, ok),
                                   est.curvature[ok], np.full(n_ok, image.camera))
        t4 = time.perf_counter()
        t["noise"] += t1 - t0
        t["back_project"] += t2 - t1
        t["crop"] += t3 - t2
        t["normals"] += t4 - t3
        n_raw = int(np.count_nonzero(dimg.points.valid[::spec.pixel_stride,
                                                       ::spec.pixel_stride]))
        if dimg.nonfinite:
            log.info("%s: dropped %d NaN/inf depths", image.name, dimg.nonfinite)
        if n_raw == 0:
            log.warning("%s sees nothing (no valid depth)", image.name)
        elif len(cropped) == 0:
            log.warning("%s: no points inside the crop box", image.name)
        stages.append(CameraStage(image.name, image.camera, image.X_WC, cropped, cloud, n_raw,
                                  dimg.nonfinite, dimg.out_of_range, len(cropped) - n_ok,
                                  image, depth, spec.pixel_stride))
    t5 = time.perf_counter()
    status = _status(stages)
    t6 = time.perf_counter()
    final = voxel_downsample_clouds([s.cloud for s in stages], spec.voxel_size, status)
    t7 = time.perf_counter()
    t["merge"], t["downsample"] = t6 - t5, t7 - t6
    if final.empty:
        log.warning("perception produced an empty cloud: %s", status)
    return PipelineResult(final, stages, (lower, upper), {k: 1e3 * v for k, v in t.items()},
                          merge_status=status)


def _rows(a: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """a[keep] for (N, 3) ``a``, as a transposed (3, M) array (each coordinate contiguous)."""
    return np.compress(keep, a.T, axis=1).T


def _status(stages: list[CameraStage]) -> CloudStatus:
    if not stages or all(s.n_raw == 0 for s in stages):
        return CloudStatus.NO_DEPTH
    if all(len(s.cropped) == 0 for s in stages):
        return CloudStatus.EMPTY_CROP
    if all(s.cloud.empty for s in stages):
        return CloudStatus.NO_NORMALS
    return CloudStatus.OK


def bin_crop_box(scenario: Scenario, bin_index: int) -> tuple[np.ndarray, np.ndarray]:
    """The crop box in W of station bin ``bin_index``."""
    return crop_box_W(station_bins(scenario.scene.bin)[bin_index], scenario.perception.crop)


def perceive(state, bin_index: int | None = None, *, scenario: Scenario | None = None,
             rendered: RenderedScene | None = None) -> PipelineResult:
    """Render ``state`` with the scenario's cameras and run the pipeline for one bin.

    bin_index: default the scene's receiving bin. ``rendered`` reuses a built
    diagram (see ``build_rendered_scene``); its render time is reported separately.
    """
    rendered = rendered or build_rendered_scene(state, scenario=scenario)
    scenario = rendered.rig.scenario
    b = scenario.scene.bin_index if bin_index is None else bin_index
    t0 = time.perf_counter()
    images = rendered.capture(b)
    render_ms = 1e3 * (time.perf_counter() - t0)
    result = process_images(images, scenario.perception, bin_crop_box(scenario, b),
                            scenario.rng(Stream.PERCEPTION_NOISE))
    result.render_ms = render_ms
    return result
