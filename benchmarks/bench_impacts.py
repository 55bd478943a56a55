"""Impact benchmark: do boxes dropped onto a bin floor bounce back faster than they fell?

A box released over a bin lands on the floor at 1-2.5 m/s (a 5-30 cm drop).
Each trial sets one box just above bin 0's floor in an orientation (uniformly
random, or near flat as a box grasped top-down off a face is released),
moving down at the impact speed, and records the fastest upward speed of its
centre over the next 0.3 s. A real box of cardboard or tin rebounds at a
fraction of its impact speed; anything faster is energy the contact solver
made. Trials run at the scenario's physics (hydroelastic contact, SAP, 2 ms
steps, 5e7 Pa) and at variants that change one parameter, on the same
orientations, with their wall time per simulated second.

    python benchmarks/bench_impacts.py [--trials 60] [--speeds 1.0 2.2]

Writes benchmarks/results/impacts.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, describe  # noqa: E402
from binpick.experiments.stats import wilson_interval
from binpick.loader import load_scenario, replace_path
from binpick.models.objects import make_object, primitive_object
from binpick.scene.drop import build_scene_station

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
# The boxes dropped: the thin YCB gelatin box, and a random box of the `all` set (the
# one a station run lost: released over the target bin, thrown out of the cell).
BOXES = {"009_gelatin_box": None, "box 75 x 39 x 60 mm": (0.0746, 0.0386, 0.0603)}
BOX_MASS = 0.087  # kg, the random box's
# One parameter changed at a time, against the scenario's physics.
VARIANTS = {"scenario physics": {}, "time step 1 ms": {"physics.time_step": 1e-3},
            "modulus 1e7 Pa": {"physics.hydroelastic_modulus": 1e7}}
REBOUND = 1.0  # m/s: an upward speed past this after the impact is counted
WATCH = 0.3  # s simulated after the release
GAP = 0.005  # m between the box's lowest corner and the floor at the start
MAX_TILT = np.radians(5.0)  # of the "near flat" landings
FAMILIES = ("any", "near flat")


def box_spec(name: str, size):
    if size is None:
        return make_object(name, np.random.default_rng(0))
    return primitive_object("box", "box", size, BOX_MASS)


def orientations(n: int, seed: int, family: str) -> list[RotationMatrix]:
    """n seeded rotations: "any" uniformly random (normalised Gaussian quaternions), or
    "near flat": a random face down, tilted by up to MAX_TILT about a random horizontal
    axis, at a random yaw (how a box grasped top-down off a flat face is released)."""
    rng = np.random.default_rng(seed)
    if family == "any":
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return [RotationMatrix(Quaternion(w)) for w in q]
    faces = [RotationMatrix(), RotationMatrix.MakeXRotation(np.pi / 2),
             RotationMatrix.MakeYRotation(np.pi / 2)]
    out = []
    for _ in range(n):
        axis = np.r_[rng.normal(size=2), 0.0]
        tilt = RotationMatrix(AngleAxis(rng.uniform(0, MAX_TILT), axis / np.linalg.norm(axis)))
        yaw = RotationMatrix.MakeZRotation(rng.uniform(0, 2 * np.pi))
        out.append(tilt.multiply(yaw).multiply(faces[rng.integers(3)]))
    return out


def trial_set(overrides: dict, spec, speed: float, rotations) -> dict:
    """The fastest upward speed after the impact for each rotation, and the wall time."""
    scenario = load_scenario("clutter_3d")
    for path, value in overrides.items():
        scenario = replace_path(scenario, path, value)
    scenario = scenario.validate()
    station = build_scene_station(scenario, [spec])
    plant, body = station.plant, station.bodies[0]
    floor = np.asarray(station.bins[0].p_WB, float)
    half = np.asarray(spec.collision[0].half_extents, float)
    rebound, wall, sim = [], 0.0, 0.0
    for R in rotations:
        simulator = Simulator(station.diagram)
        context = simulator.get_mutable_context()
        pc = plant.GetMyMutableContextFromRoot(context)
        low = np.abs(R.matrix()) @ half  # the box's half-height along z in this pose
        plant.SetFreeBodyPose(pc, body, RigidTransform(R, floor + [0.0, 0.0, low[2] + GAP]))
        plant.SetFreeBodySpatialVelocity(pc, body, SpatialVelocity(np.zeros(3),
                                                                  np.array([0, 0, -speed])))
        simulator.Initialize()
        fastest, t, t0 = 0.0, 0.0, time.perf_counter()
        try:
            while t < WATCH - 1e-9:
                t += scenario.physics.time_step
                simulator.AdvanceTo(t)
                v = plant.EvalBodySpatialVelocityInWorld(pc, body).translational()
                fastest = max(fastest, float(v[2]))
        except RuntimeError:  # a solver failure counts as the worst rebound
            fastest = float("inf")
        wall += time.perf_counter() - t0
        sim += t
        rebound.append(fastest)
    r = np.array(rebound)
    hits = int(np.sum(r > REBOUND))
    return {"trials": len(r), "rebounds": hits, "ci95": list(wilson_interval(hits, len(r))),
            "median_up": float(np.median(r)), "max_up": float(np.max(r)),
            "wall_per_sim_s": wall / sim}


def markdown(out: dict) -> str:
    lines = [f"Boxes dropped onto bin 0's floor, {out['trials']} orientations per row (seed "
             f"{out['seed']}): any (uniformly random), or near flat (a face down, tilted up "
             f"to {np.degrees(MAX_TILT):.0f} deg, as a box grasped top-down off a face is "
             f"released); a rebound is an upward speed over {REBOUND:g} m/s "
             f"within {WATCH:g} s, faster than any real box bounces. Wilson 95% intervals; wall "
             f"time per simulated second relative to the scenario's physics in the same run. "
             f"{describe(out['code'])}.", "",
             "| landing | box | impact m/s | physics | rebounds over 1 m/s | median / max "
             "upward m/s | wall vs scenario |", "|---|---|---:|---|---|---|---:|"]
    for row in out["rows"]:
        base = next(r for r in out["rows"] if r["box"] == row["box"]
                    and r["landing"] == row["landing"] and r["speed"] == row["speed"]
                    and r["variant"] == "scenario physics")
        lo, hi = row["ci95"]
        lines.append(f"| {row['landing']} | {row['box']} | {row['speed']:g} | {row['variant']} | "
                     f"{row['rebounds']}/{row['trials']} [{100 * lo:.0f}, {100 * hi:.0f}]% | "
                     f"{row['median_up']:.2f} / {row['max_up']:.1f} | "
                     f"{row['wall_per_sim_s'] / base['wall_per_sim_s']:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--speeds", type=float, nargs="+", default=[1.0, 2.2])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.trials < 1 or any(not (0 < s < 20) for s in args.speeds):
        ap.error("--trials must be >= 1 and each speed in (0, 20) m/s")
    code = code_version()
    rows = []
    for family in FAMILIES:
        rotations = orientations(args.trials, args.seed, family)
        for name, size in BOXES.items():
            spec = box_spec(name, size)
            for speed in args.speeds:
                for variant, overrides in VARIANTS.items():
                    row = trial_set(overrides, spec, speed, rotations)
                    row.update(box=name, speed=speed, variant=variant, landing=family)
                    rows.append(row)
                    print(f"{family}, {name}, {speed:g} m/s, {variant}: {row['rebounds']}/"
                          f"{row['trials']} rebounds, max {row['max_up']:.1f} m/s", flush=True)
    out = {"code": code, "seed": args.seed, "trials": args.trials, "rows": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "impacts.json").write_text(json.dumps(out, indent=1))
    md = markdown(out)
    (RESULTS / "impacts.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
