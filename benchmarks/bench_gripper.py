"""Benchmark: single-object picks with the floating WSG 50, per library object.

For every library object, each trial drops that one object into bin 0 (a new
seed per trial, so a new resting pose and, for primitives, new dimensions),
computes a model-based top-down grasp from the object's true geometry and
settled pose (an oracle: this measures execution, not grasp selection), and
runs it in physics with ``run_grasp_trial``. Success rates come with their
trial counts and Wilson 95% intervals; the outcome of every trial is counted
by type.

Speed: the trial's simulation wall time is compared with a peer measured in
the same run on the same input, the same scene simulated for the same
simulated time without the gripper ("gripper cost" = trial / scene-only).

    PYTHONPATH=src /work/venv/bin/python benchmarks/bench_gripper.py [--quick]

writes benchmarks/results/gripper.json and benchmarks/results/gripper.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from binpick.experiments.grasp_trial import GraspStatus, run_grasp_trial
from binpick.experiments.stats import wilson_interval as wilson
from binpick.loader import load_scenario
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.models.objects import NAMES, ObjectSpec, Shape
from binpick.scene.drop import build_scene_station, generate
from binpick.scene.state import SceneState
from binpick.spec import ObjectSelection

RESULTS = Path(__file__).resolve().parent / "results"
# Oracle grasp margins (m): width left free between open pads and the object,
# fingertip clearance above the floor, pad kept below the object's top.
WIDTH_MARGIN = 0.015
FLOOR_CLEARANCE = 0.015
TOP_MARGIN = 0.012
WALL_MARGIN = 0.01
GRID = 0.004  # m, spacing of the points sampling each object's volume
YAWS = 72  # closing directions tried, over 180 degrees




# ------------------------------------------------------------------ oracle


def _shape_points_S(shape: Shape) -> np.ndarray:
    """(P, 3) grid points inside ``shape`` (its surface included), in its frame S."""
    axes = [np.linspace(-e, e, max(2, int(math.ceil(2 * e / GRID)) + 1))
            for e in shape.half_extents]
    p = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    return p[shape.contains(p)]


def object_points_W(spec: ObjectSpec, X_WO: np.ndarray) -> np.ndarray:
    """(P, 3) points filling ``spec``'s collision shapes, in W."""
    parts = []
    for shape in spec.collision:
        X_OS = RigidTransform(RollPitchYaw(*shape.rpy_OS), np.array(shape.p_OS)).GetAsMatrix4()
        X_WS = X_WO @ X_OS
        p = _shape_points_S(shape)
        parts.append(p @ X_WS[:3, :3].T + X_WS[:3, 3])
    return np.vstack(parts)


def oracle_grasp(state: SceneState, index: int = 0) -> RigidTransform | None:
    """A top-down grasp of object ``index`` from its true geometry, or None if none fits.

    Pads at the object's mid-height, kept TOP_MARGIN under its top, low enough
    that the palm stays TOP_MARGIN above the top, and FLOOR_CLEARANCE above the
    floor; the closing direction is the horizontal one in which the object,
    over the fingers' height span, is narrowest while the palm's footprint
    stays clear of the bin walls.
    """
    spec = state.scenario.scene
    bin_ = station_bins(spec.bin)[spec.bin_index]
    floor_z = bin_.p_WB[2]  # B's origin is the floor's top face
    p_W = object_points_W(state.objects[index], state.X_WO[index])
    z_lo, z_hi = p_W[:, 2].min(), p_W[:, 2].max()
    palm_to_pad = WSG_50.pad_center_y - WSG_50.palm_half_extents[1]
    z_pad = max(min(0.5 * (z_lo + z_hi), z_hi - TOP_MARGIN),
                z_hi - palm_to_pad + TOP_MARGIN, floor_z + FLOOR_CLEARANCE)
    # The fingers span y_G from the tip (pad centre + tip offset) to their base.
    finger_base = WSG_50.fingertip_y - WSG_50.finger_size[1]
    band = p_W[(p_W[:, 2] >= z_pad - (WSG_50.fingertip_y - WSG_50.pad_center_y))
               & (p_W[:, 2] <= z_pad + (WSG_50.pad_center_y - finger_base))]
    if len(band) == 0:
        return None
    theta = np.linspace(0.0, math.pi, YAWS, endpoint=False)
    u = np.c_[np.cos(theta), np.sin(theta)]  # (T, 2) closing directions x_G
    v = np.c_[-u[:, 1], u[:, 0]]  # (T, 2) the other horizontal axis, z_G up to sign
    pu, pv = band[:, :2] @ u.T, band[:, :2] @ v.T  # (P, T)
    width = pu.max(axis=0) - pu.min(axis=0)
    centre = (0.5 * (pu.max(axis=0) + pu.min(axis=0)))[:, None] * u \
        + (0.5 * (pv.max(axis=0) + pv.min(axis=0)))[:, None] * v  # (T, 2)
    # The palm's footprint must stay WALL_MARGIN inside the bin's walls.
    hx, _, hz = WSG_50.palm_half_extents
    signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    corners = (centre[:, None, :] + signs[None, :, 0, None] * hx * u[:, None, :]
               + signs[None, :, 1, None] * hz * v[:, None, :])  # (T, 4, 2)
    flat = np.c_[corners.reshape(-1, 2), np.zeros(4 * YAWS)]
    clear = bin_.contains_xy(flat, margin=WALL_MARGIN).reshape(YAWS, 4).all(axis=1)
    ok = clear & (width <= WSG_50.max_pad_width - WIDTH_MARGIN)
    if not ok.any():
        return None
    best = int(np.flatnonzero(ok)[np.argmin(width[ok])])
    x = np.r_[u[best], 0.0]
    y = np.array([0.0, 0.0, -1.0])
    R = RotationMatrix(np.column_stack([x, y, np.cross(x, y)]))
    return RigidTransform(R, np.r_[centre[best], z_pad + WSG_50.pad_center_y])


# ------------------------------------------------------------------- peer


def scene_only_wall(state: SceneState, sim_time: float) -> float:
    """Wall seconds to simulate ``state`` without the gripper for ``sim_time`` s."""
    scene = build_scene_station(state.scenario, state.objects)
    simulator = Simulator(scene.diagram)
    pc = scene.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for body, X in zip(scene.bodies, state.X_WO):
        scene.plant.SetFreeBodyPose(pc, body, RigidTransform(X))
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(sim_time)
    return time.perf_counter() - t0


# -------------------------------------------------------------------- main


CONDITIONS = {"hold": False, "shake": True}  # name -> ExecutionSpec.shake


def run(trials: int, seed: int, conditions: tuple[str, ...], names: tuple[str, ...]) -> dict:
    """Every condition runs on the same dropped scene and the same oracle grasp."""
    base = load_scenario({"seed": seed})
    rows = []
    for name in names:
        for k in range(trials):
            scene = dataclasses.replace(base.scene, objects=ObjectSelection(count=1,
                                                                           names=(name,)))
            scenario = dataclasses.replace(base, seed=seed + k, scene=scene)
            state = generate(scenario)
            X_WG = oracle_grasp(state)
            for condition in conditions:
                row = {"condition": condition, "object": name, "seed": seed + k,
                       "scene_status": state.quality.status}
                if X_WG is None:
                    rows.append({**row, "status": "no_grasp"})
                    continue
                execution = dataclasses.replace(base.execution, shake=CONDITIONS[condition])
                outcome = run_grasp_trial(state, X_WG, execution=execution)
                peer = scene_only_wall(state, outcome.timings.sim_time)
                rows.append({**row, "status": outcome.status.value, "reason": outcome.reason,
                             "width_at_close": outcome.width_at_close,
                             "build_wall": outcome.timings.build_wall,
                             "simulate_wall": outcome.timings.simulate_wall,
                             "sim_time": outcome.timings.sim_time, "peer_wall": peer,
                             "X_WG": X_WG.GetAsMatrix4().tolist()})
                print(f"{name:22s} seed {seed + k:3d} {condition:5s}: {outcome.status.value:15s} "
                      f"{outcome.timings.total_wall:5.2f} s wall, {outcome.reason}", flush=True)
    return {
        "benchmark": "gripper: single-object picks, oracle top-down grasp, empty bin",
        "trials_per_object": trials, "seed": seed,
        "execution": dataclasses.asdict(base.execution),
        "conditions": {c: summarize([r for r in rows if r["condition"] == c])
                       for c in conditions},
        "rows": rows,
    }


def summarize(rows: list[dict]) -> dict:
    statuses = [s.value for s in GraspStatus] + ["no_grasp"]

    def stats(group: list[dict]) -> dict:
        n = len(group)
        k = sum(r["status"] == "success" for r in group)
        ran = [r for r in group if "simulate_wall" in r]
        out = {"n": n, "success": k, "rate": k / n if n else 0.0, "wilson95": wilson(k, n),
               "outcomes": {s: sum(r["status"] == s for r in group) for s in statuses}}
        if ran:
            walls = [r["build_wall"] + r["simulate_wall"] for r in ran]
            out["wall_median"] = statistics.median(walls)
            out["sim_time_median"] = statistics.median(r["sim_time"] for r in ran)
            out["gripper_cost_median"] = statistics.median(
                r["simulate_wall"] / r["peer_wall"] for r in ran)
        return out

    names = list(dict.fromkeys(r["object"] for r in rows))
    return {"per_object": {n: stats([r for r in rows if r["object"] == n]) for n in names},
            "overall": stats(rows),
            "attempted": stats([r for r in rows if r["status"] != "no_grasp"])}


def markdown(summary: dict) -> str:
    text = ""
    for condition, stats in summary["conditions"].items():
        text += _table(summary, condition, stats) + "\n"
    return text + ("wall/trial: median build + simulate wall seconds; gripper cost: median of "
                   "trial simulate wall over the same scene simulated without the gripper for "
                   "the same simulated time (same run, same input).\n")


def _table(summary: dict, condition: str, stats: dict) -> str:
    ex = summary["execution"]
    what = (f"close at {ex['closing_force']:g} N, lift {ex['lift_height']:g} m, "
            f"hold {ex['hold_time']:g} s")
    if CONDITIONS[condition]:
        what += (f", shake {ex['shake_cycles']} cycles at {ex['shake_frequency']:g} Hz "
                 f"({ex['shake_amplitude']:g} m, {ex['shake_angle']:g} rad), hold")
    lines = [
        f"Single-object picks, floating WSG 50, oracle top-down grasp, condition "
        f"**{condition}** ({what}); {summary['trials_per_object']} drops per object, seeds "
        f"from {summary['seed']}.",
        "",
        "| object | n | success | rate | Wilson 95% | outcomes (other than success) "
        "| wall/trial (s) | sim/trial (s) | gripper cost |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def row(name: str, s: dict) -> str:
        other = ", ".join(f"{k} {v}" for k, v in s["outcomes"].items() if v and k != "success")
        lo, hi = s["wilson95"]
        wall = f"{s['wall_median']:.2f}" if "wall_median" in s else "-"
        sim = f"{s['sim_time_median']:.2f}" if "sim_time_median" in s else "-"
        cost = f"{s['gripper_cost_median']:.1f}x" if "gripper_cost_median" in s else "-"
        return (f"| {name} | {s['n']} | {s['success']} | {s['rate']:.0%} | "
                f"[{lo:.2f}, {hi:.2f}] | {other or '-'} | {wall} | {sim} | {cost} |")

    for name, s in stats["per_object"].items():
        lines.append(row(name, s))
    lines.append(row("**all**", stats["overall"]))
    lines.append(row("**all, grasp found**", stats["attempted"]))
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 trials per object")
    parser.add_argument("--trials", type=int, default=8, help="trials per object (default 8)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--conditions", nargs="+", choices=list(CONDITIONS),
                        default=list(CONDITIONS), help="execution variants (default both)")
    parser.add_argument("--objects", nargs="*", default=list(NAMES), help="library names")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("--report-only", action="store_true",
                        help="re-render the tables from an existing <out>/gripper.json")
    args = parser.parse_args()
    out = Path(args.out)
    if args.report_only:
        summary = json.loads((out / "gripper.json").read_text())
        for condition in summary["conditions"]:
            summary["conditions"][condition] = summarize(
                [r for r in summary["rows"] if r["condition"] == condition])
        (out / "gripper.json").write_text(json.dumps(summary, indent=1))
        (out / "gripper.md").write_text(markdown(summary))
        print(markdown(summary))
        return 0
    trials = 2 if args.quick else args.trials
    if trials <= 0:
        parser.error(f"--trials {trials}; expected a positive count")
    t0 = time.perf_counter()
    unknown = sorted(set(args.objects) - set(NAMES))
    if unknown:
        parser.error(f"unknown object(s) {', '.join(unknown)}; expected from {', '.join(NAMES)}")
    summary = run(trials, args.seed, tuple(args.conditions), tuple(args.objects))
    summary["total_wall"] = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    (out / "gripper.json").write_text(json.dumps(summary, indent=1))
    text = markdown(summary)
    (out / "gripper.md").write_text(text)
    print(text)
    print(f"total {summary['total_wall']:.0f} s; wrote {out / 'gripper.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
