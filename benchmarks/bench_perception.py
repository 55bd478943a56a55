"""Perception benchmark: pipeline speed by stage, normals vs Drake and Open3D, accuracy.

Run: python benchmarks/bench_perception.py [--quick]
Writes benchmarks/results/perception.json and perception.md; both record the
commit they ran on (see _provenance.py).

Speed: the full pipeline for 3 cameras at 640x480 over a settled 10-object bin
(scenario clutter_3d), median wall time per stage; the normal estimators timed
on the same per-camera cropped clouds, as ratios to Open3D (and Drake) measured
in the same run; the reference configuration (Drake's DepthImageToPointCloud,
Crop, EstimateNormals(radius 0.1, 30 neighbours) per camera, then 5 mm voxels)
on the same images. Both pipelines are timed from depth images to the
down-sampled cloud: their set-up (the reference's conversion systems, our
scratch buffers) is built before timing, and both get a warm-up call.
The pipeline as first merged (7fdfe63) is not re-run: its last figures, with
their commit, are in results/perception_v1.json and quoted as such.
Accuracy: median and 95th-percentile angle error against analytic normals on
ray-cast shapes, noise-free and with range-dependent depth noise, beside the
coverage (the share of the points that got a normal; the errors are over those).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Concatenate, DepthImageToPointCloud, Fields, PointCloud
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageDepth32F

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, describe  # noqa: E402
from binpick.loader import load_scenario
from binpick.perception.crop import crop_mask
from binpick.perception.depth import back_project, back_project_image
from binpick.perception.image_normals import image_normals
from binpick.perception.knn_normals import pca_normals
from binpick.perception.noise import add_depth_noise
from binpick.perception.pipeline import bin_crop_box, process_images
from binpick.perception.render import build_rendered_scene
from binpick.perception.scratch import scratch
from binpick.perception.synthetic import (
    Box,
    Cylinder,
    Plane,
    Sphere,
    angle_error_deg,
    intrinsics_for,
    look_at,
    render,
)
from binpick.runtime import keep_freed_memory
from binpick.scene.drop import generate
from binpick.spec.perception import NoiseSpec, NormalSpec

RESULTS = Path(__file__).resolve().parent / "results"
V1_RECORD = RESULTS / "perception_v1.json"  # the retired first version's last figures
MAIN = "binpick depth_image (7x7 px)"
REFERENCE = "reference: Drake Crop + EstimateNormals(r=0.1, 30) per camera + 5 mm voxels"
RADIUS, K = 0.02, 30  # equal neighbourhoods for every estimator in the comparison
BALL = "binpick depth_image, 3D ball (7x7 px, r = 4.2 px)"
HAVE_O3D = importlib.util.find_spec("open3d") is not None


def timed(fn, reps: int) -> tuple[float, object]:
    """Median wall ms over ``reps`` calls, and the last result."""
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times), out


# ------------------------------------------------------------ normal estimators


def drake_normals(p_W, p_WC, radius=RADIUS, k=K):
    pc = PointCloud(len(p_W), Fields(BaseField.kXYZs | BaseField.kNormals))
    pc.mutable_xyzs()[:] = p_W.T
    pc.EstimateNormals(radius, k, True)
    pc.FlipNormalsTowardPoint(p_WC)
    return pc.normals().T.copy()


def open3d_normals(p_W, p_WC, radius=RADIUS, k=K):
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p_W))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=k))
    pc.orient_normals_towards_camera_location(p_WC)
    return np.asarray(pc.normals)


def ours_pca(points, keep, image):
    return pca_normals(points.p_W[keep], image.p_WC, k=K, radius=RADIUS).normals


def _want(points, keep):
    """(H, W) mask of the pixels of ``points.p_W[keep]`` (row-major, like the points)."""
    want = np.zeros(points.valid.shape, bool)
    want.reshape(-1)[points.pixels[keep]] = True
    return want


def ours_depth_image(points, keep, image, ball=None):
    """As the pipeline runs it: the point image in W, normals at the wanted pixels from
    neighbours among them (the kNN estimators get the same points)."""
    spec = NormalSpec()  # the scenario default: a 7x7 pixel window
    img = back_project_image(image, points.depth, scratch("P_W", (3, *points.depth.shape))).points
    want = _want(points, keep)
    return image_normals(img, want, spec.window, spec.depth_jump, want, ball).normals


def ours_depth_image_ball(points, keep, image):
    return ours_depth_image(points, keep, image, NormalSpec().ball_radius)


def estimators():
    """name -> fn(points, keep, image) -> (N, 3) normals in W."""
    out = {
        "binpick depth_image (7x7 px)": ours_depth_image,
        BALL: ours_depth_image_ball,
        "binpick pca (k=30, r=2 cm)": ours_pca,
        "Drake EstimateNormals (r=2 cm, 30)": lambda pts, keep, im: drake_normals(
            pts.p_W[keep], im.p_WC),
    }
    if HAVE_O3D:
        out["Open3D estimate_normals (r=2 cm, 30)"] = lambda pts, keep, im: open3d_normals(
            pts.p_W[keep], im.p_WC)
    return out


# ------------------------------------------------------------ reference pipeline


class ReferencePipeline:
    """The reference material's settings with Drake built-ins.

    Set-up, done once as a station builds its diagram once: one
    DepthImageToPointCloud per camera, its context and its camera pose. A call
    does the per-frame work our pipeline does, from the depth images to the
    down-sampled cloud: copy each depth image in, back-project, crop, estimate
    and orient normals, concatenate, down-sample.
    """

    def __init__(self, images, crop_box, voxel=0.005):
        self.lo, self.hi = crop_box
        self.voxel = voxel
        self.cameras = []
        for image in images:
            builder = DiagramBuilder()
            system = builder.AddSystem(DepthImageToPointCloud(image.intrinsics.camera_info(),
                                                              fields=BaseField.kXYZs))
            diagram = builder.Build()
            context = diagram.CreateDefaultContext()
            system_context = system.GetMyContextFromRoot(context)
            system.camera_pose_input_port().FixValue(system_context, RigidTransform(image.X_WC))
            h, w = image.depth.shape
            self.cameras.append((diagram, context, system, system_context, ImageDepth32F(w, h)))

    def __call__(self, images):
        clouds = []
        for (_, _, system, context, depth), image in zip(self.cameras, images):
            depth.mutable_data[:, :, 0] = image.depth
            system.depth_image_input_port().FixValue(context, depth)  # a new frame
            pc = system.point_cloud_output_port().Eval(context).Crop(self.lo, self.hi)
            pc.EstimateNormals(0.1, 30, True)
            pc.FlipNormalsTowardPoint(image.p_WC)
            clouds.append(pc)
        return Concatenate(clouds).VoxelizedDownSample(self.voxel, True)


# ------------------------------------------------------------ benchmark parts


def speed(quick: bool) -> dict:
    scenario = load_scenario("clutter_3d")
    t0 = time.perf_counter()
    state = generate(scenario)
    scene_s = time.perf_counter() - t0
    rendered = build_rendered_scene(state)
    plant_context = rendered.plant.GetMyMutableContextFromRoot(rendered.context)
    q = rendered.plant.GetPositions(plant_context)
    rendered.capture(0)  # VTK's one-time set-up

    def render_once():
        rendered.plant.SetPositions(plant_context, q)  # invalidates the cached images
        return rendered.capture(0)

    reps = 3 if quick else 7
    render_ms, images = timed(render_once, reps)
    box = bin_crop_box(scenario, 0)
    configs = {
        MAIN: scenario.perception,
        "binpick depth_image (7x7 px), pixel_stride 2": dataclasses.replace(scenario.perception,
                                                                     pixel_stride=2),
        "binpick pca (k=30, r=2 cm)": dataclasses.replace(
            scenario.perception, normals=dataclasses.replace(scenario.perception.normals,
                                                             method="pca")),
        BALL: dataclasses.replace(
            scenario.perception, normals=dataclasses.replace(scenario.perception.normals,
                                                             neighbourhood="ball")),
    }
    pipelines = {}
    # Results are dropped as they come, as in a perceive loop; the default gets more runs.
    for name, spec in configs.items():
        n_runs = (max(reps, 5) if quick else 3 * reps) if name == MAIN else \
            1 if "pca" in name and quick else reps
        process_images(images, spec, box)
        runs_ = []
        for _ in range(n_runs):
            t0 = time.perf_counter()
            r = process_images(images, spec, box)
            wall_ms = 1e3 * (time.perf_counter() - t0)
            runs_.append((dict(r.timings_ms), len(r.merged), len(r.cloud), wall_ms))
            del r
        stages = {k: statistics.median(t[0][k] for t in runs_) for k in runs_[0][0]}
        pipelines[name] = {
            # total: wall time of the whole call, as the reference is timed
            "stages_ms": stages, "total_ms": statistics.median(t[3] for t in runs_),
            "stages_sum_ms": statistics.median(sum(t[0].values()) for t in runs_),
            "runs": n_runs, "cropped_points": runs_[-1][1], "output_points": runs_[-1][2],
        }
    # Normal estimators alone, on the same per-camera cropped clouds. The two
    # depth-image ones go first and round-robin (same load for both); the
    # OpenMP-threaded peers (Drake, Open3D) after them, so that their idle spinning
    # threads cannot slow the others down.
    per_cam = []
    for image in images:
        pts = back_project(image)
        per_cam.append((pts, crop_mask(pts.p_W, *box), image))
    normals = {}
    fns = estimators()
    fast = [n for n in fns if "depth_image" in n]
    for name in fast:
        fns[name](*per_cam[0])  # warm-up (caches, work arrays)
    times = {name: [] for name in fast}
    for _ in range(reps):
        for name in fast:
            t0 = time.perf_counter()
            [fns[name](*c) for c in per_cam]
            times[name].append(1e3 * (time.perf_counter() - t0))
    for name in fast:
        normals[name] = {"ms": statistics.median(times[name]), "runs": reps}
    for name, fn in fns.items():
        if name in fast:
            continue
        n_runs = 1 if quick else 3
        ms, _ = timed(lambda fn=fn: [fn(*c) for c in per_cam], n_runs)
        normals[name] = {"ms": ms, "runs": n_runs}

    # The reference last (its normals are OpenMP-threaded, like the peers above), set up
    # and warmed up before timing, as the pipelines above are.
    reference = ReferencePipeline(images, box)
    reference(images)
    ref_runs = 1 if quick else 3
    ref_ms, ref_cloud = timed(lambda: reference(images), ref_runs)
    pipelines[REFERENCE] = {"stages_ms": {}, "total_ms": ref_ms, "cropped_points": None,
                            "output_points": ref_cloud.size(), "runs": ref_runs}
    peer = "Open3D estimate_normals (r=2 cm, 30)" if HAVE_O3D else \
        "Drake EstimateNormals (r=2 cm, 30)"
    for v in normals.values():
        v["speedup_vs_peer"] = normals[peer]["ms"] / v["ms"]
    return {"scene_seconds": scene_s, "scene_status": state.quality.status,
            "render_ms_3_cameras": render_ms, "pipelines": pipelines, "normals": normals,
            "normals_peer": peer, "cropped_points": int(sum(c[1].sum() for c in per_cam)),
            "open3d": HAVE_O3D}


ACCURACY_SHAPES = {
    "plane": [Plane((0.1, -0.05, 1.0), 0.0)],
    "sphere (r=6 cm)": [Sphere((0.0, 0.0, 0.06), 0.06), Plane((0, 0, 1), 0.0)],
    "cylinder (r=4 cm)": [Cylinder((0.0, 0.0), 0.04, 0.0, 0.12), Plane((0, 0, 1), 0.0)],
    "box, within 5 mm of an edge": [Box((-0.05, -0.04, 0.0), (0.05, 0.04, 0.08)),
                                    Plane((0, 0, 1), 0.0)],
}


def _near_box_edge(p, box: Box, dist=0.005):
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    near_face = (np.abs(p - lo) < dist) | (np.abs(p - hi) < dist)
    return near_face.sum(axis=1) >= 2


def accuracy(quick: bool) -> dict:
    K_img = intrinsics_for(640, 480)
    X_WC = look_at((0.3, -0.4, 0.6), (0.0, 0.0, 0.05))
    noise = NoiseSpec(enabled=True, dropout=0.0)  # sigma = 0.5 mm + 1.5 mm * z^2 (~1.2 mm)
    out = {}
    for shape_name, shapes in ACCURACY_SHAPES.items():
        view = render(shapes, X_WC, K_img)
        for noisy in (False, True):
            image = view.image
            if noisy:
                depth = add_depth_noise(image.depth, noise, np.random.default_rng(7))
                image = dataclasses.replace(image, depth=depth)
            pts = back_project(image)
            keep = view.shape.reshape(-1)[pts.pixels] == 0
            if shape_name.startswith("box"):
                exact = back_project(view.image)
                keep &= _near_box_edge(exact.p_W, shapes[0])
            gt = view.normals_W.reshape(-1, 3)[pts.pixels[keep]]
            for name, fn in estimators().items():
                n = fn(pts, keep, image)
                err = angle_error_deg(n, gt)
                err = err[np.isfinite(err)]
                out.setdefault(shape_name, {}).setdefault(name, {})[
                    "noisy" if noisy else "noise-free"] = {
                    "median_deg": float(np.median(err)), "p95_deg": float(np.percentile(err, 95)),
                    "points": int(keep.sum()), "with_normal": int(err.size)}
    return out


# ------------------------------------------------------------ report


def coverage(cell: dict) -> str:
    """The share of points with a normal: '100%' only when every point has one."""
    if cell["with_normal"] == cell["points"]:
        return "100%"
    return f"{min(100 * cell['with_normal'] / cell['points'], 99.9):.1f}%"


def v1_note(ours: dict) -> list[str]:
    """The retired first version's last figures, quoted with their commit."""
    if not V1_RECORD.exists():
        return []
    v1 = json.loads(V1_RECORD.read_text())
    before, then = v1["pipeline"]["before"], v1["pipeline"]["default_same_run"]
    return ["", f"The pipeline as first merged (7fdfe63) is no longer re-run. At commit "
            f"{v1['code']['version'][:7]} ({v1['code']['date']}), on these images and "
            f"interleaved with that commit's default pipeline ({then['total_ms']:.1f} ms), it "
            f"took {before['total_ms']:.1f} ms ({then['speedup_vs_before']:.1f}x the default's "
            f"time, the median of the per-run ratios; `results/perception_v1.json` holds its "
            f"figures, accuracy included). This run's default took {ours['total_ms']:.1f} ms, "
            f"on another day's machine load."]


def markdown(res: dict) -> str:
    s = res["speed"]
    lines = [
        f"Perception benchmark ({'quick' if res['quick'] else 'full'} run, "
        f"{res['machine']}; {describe(res['code'])}). Scene: clutter_3d, 10 objects, seed 0, "
        f"3 cameras 640x480; {s['cropped_points']} cropped points.",
        "",
        f"Rendering (RenderEngineVtk, 3 depth images): **{s['render_ms_3_cameras']:.0f} ms**, "
        "reported separately from processing.",
        "",
        "| pipeline (processing only) | total ms | back_project | crop | normals | merge | "
        "downsample | cropped pts | output pts | runs |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, p in s["pipelines"].items():
        st = p["stages_ms"]
        cells = [f"{st[k]:.1f}" if k in st else "-" for k in
                 ("back_project", "crop", "normals", "merge", "downsample")]
        lines.append(f"| {name} | {p['total_ms']:.1f} | " + " | ".join(cells)
                     + f" | {p['cropped_points'] or '-'} | {p['output_points']} | "
                     + f"{p.get('runs', '-')} |")
    ref = s["pipelines"][REFERENCE]
    ours = s["pipelines"][MAIN]
    lines += ["", "total: median wall time of a whole call, depth images in, down-sampled "
              "cloud out; every pipeline's set-up (the reference's conversion systems, our "
              "work arrays) is built before timing, after a warm-up call. Default pipeline vs "
              f"the reference configuration: **{ref['total_ms'] / ours['total_ms']:.0f}x**.",
              "", "merge is on demand now (the down-sample reads the per-camera clouds), so "
              "its cost moved into downsample."]
    lines += v1_note(ours)
    lines += ["", f"| normal estimation, same cropped clouds (3 cameras) | ms | runs | speed vs "
              f"{s['normals_peer']} |", "|---|---|---|---|"]
    for name, v in s["normals"].items():
        lines.append(f"| {name} | {v['ms']:.1f} | {v['runs']} | {v['speedup_vs_peer']:.2f}x |")
    if not s["open3d"]:
        lines += ["", "Open3D is not installed (`pip install open3d==0.20.0`): its row is "
                  "skipped and Drake is the peer."]
    lines += ["", "Angle error of normals vs analytic ground truth, degrees, median / p95, and "
              "in brackets the coverage: the share of the points that got a normal (the errors "
              "are over those; a method that declines hard points looks better than it is "
              "unless both are read). Camera 0.73 m away, 640x480; noise sigma = 0.5 mm + "
              "1.5 mm z^2.", ""]
    methods = list(next(iter(res["accuracy"].values())))
    lines.append("| shape | noise | " + " | ".join(methods) + " |")
    lines.append("|---|---|" + "---|" * len(methods))
    for shape, per in res["accuracy"].items():
        for cond in ("noise-free", "noisy"):
            cells = [f"{per[m][cond]['median_deg']:.2f} / {per[m][cond]['p95_deg']:.2f} "
                     f"({coverage(per[m][cond])})" for m in methods]
            lines.append(f"| {shape} | {cond} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--out", type=Path, default=RESULTS,
                    help="folder for perception.json and perception.md")
    args = ap.parse_args()
    os.environ.setdefault("BINPICK_DRAKE_MODELS",
                          str(Path(__file__).resolve().parents[2] / "shared" / "drake_models"))
    malloc_tuned = keep_freed_memory()  # as the CLI and the benchmark workers run
    res = {"benchmark": "perception", "code": code_version(), "quick": args.quick,
           "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "malloc_keeps_freed_memory": malloc_tuned,
           "speed": speed(args.quick), "accuracy": accuracy(args.quick)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "perception.json").write_text(json.dumps(res, indent=1))
    md = markdown(res)
    (args.out / "perception.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
