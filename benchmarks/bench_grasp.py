"""Grasp scoring speed and feasibility: the batch scorer vs a per-candidate SceneGraph baseline.

For each sampler (antipodal, raycast, curvature) on a 5,000-point synthetic
cloud of six objects on the floor of bin 0 (analytic normals), it measures:

- batch: candidates scored per second by ``binpick.grasping.scoring.score_candidates``
  (best of several repeats over all sampled candidates);
- baseline: candidates per second of ``baseline_grasp.SceneGraphScorer`` (Drake
  HasCollisions + one ComputeSignedDistanceToPoint per cloud point) on a uniform
  random subset of the same candidates, in the same process;
- agreement of the two on that subset (finite/infinite verdicts, reasons, costs);
- the fraction of sampled candidates with finite cost, with a Wilson 95% interval.

Run: PYTHONPATH=src python benchmarks/bench_grasp.py [--quick]
Writes benchmarks/results/grasp.json and benchmarks/results/grasp.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("BINPICK_DRAKE_MODELS", str(HERE.parents[1] / "shared" / "drake_models"))

from baseline_grasp import SceneGraphScorer  # noqa: E402
from binpick.config import BinSpec  # noqa: E402
from binpick.grasping import samplers as S  # noqa: E402
from binpick.grasping.cost import REASONS, GraspScene  # noqa: E402
from binpick.grasping.scoring import plan_grasp, score_candidates  # noqa: E402
from binpick.grasping.spec import GraspConfig  # noqa: E402
from binpick.grasping.synthetic import demo_pile, sample_shapes_cloud  # noqa: E402
from binpick.models.bins import station_bins  # noqa: E402
from binpick.perception.cloud import ProcessedCloud  # noqa: E402

N_POINTS = 5000


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def make_cloud(seed: int) -> tuple[ProcessedCloud, tuple]:
    bins = station_bins(BinSpec())
    rng = np.random.default_rng(seed)
    raw = sample_shapes_cloud(demo_pile(bins[0], rng), rng, int(1.4 * N_POINTS), floor_z=0.0)
    keep = np.sort(rng.choice(len(raw), size=N_POINTS, replace=False))
    return ProcessedCloud(raw.xyz[keep], raw.normals[keep], raw.curvature[keep]), bins


def sampler_config(target: int) -> GraspConfig:
    """Sampler counts that give roughly ``target`` candidates per sampler."""
    c = GraspConfig()
    return dataclasses.replace(
        c, antipodal_samples=math.ceil(target / c.antipodal_rotations),
        raycast_samples=math.ceil(2.5 * target / c.raycast_rotations),
        curvature_samples=math.ceil(target / (c.curvature_rotations * c.curvature_depths)))


def time_best(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def run(quick: bool, seed: int) -> dict:
    target, n_base, repeats = (3000, 15, 3) if quick else (10000, 40, 5)
    cloud, bins = make_cloud(seed)
    config = sampler_config(target)
    scene = GraspScene.build(cloud, bins)
    t = time.perf_counter()
    baseline = SceneGraphScorer(cloud, config, bins)
    baseline_build = time.perf_counter() - t
    rows = []
    for name, sampler in S.SAMPLER_FUNCTIONS.items():
        rng = np.random.default_rng([seed, 1])
        t = time.perf_counter()
        X = sampler(scene, config, rng)
        t_sample = time.perf_counter() - t
        costs = score_candidates(X, scene, config)  # warm-up, and the verdicts
        t_batch = time_best(lambda X=X: score_candidates(X, scene, config), repeats)
        sub = np.sort(rng.choice(len(X), size=min(n_base, len(X)), replace=False))
        t = time.perf_counter()
        total, antipodal, _, reason, _ = baseline.score_all(X[sub])
        t_base = time.perf_counter() - t
        f = costs.finite[sub]
        agree_finite = bool(np.array_equal(np.isfinite(total), f))
        agree_reason = bool(np.array_equal(reason, costs.reason[sub]))
        max_dcost = float(np.max(np.abs(total[f] - costs.total[sub][f]), initial=0.0))
        k, n = int(costs.finite.sum()), len(X)
        lo, hi = wilson(k, n)
        batch_rate, base_rate = n / t_batch, len(sub) / t_base
        reasons = np.bincount(costs.reason, minlength=len(REASONS))
        rows.append({
            "sampler": name, "candidates": n, "sample_s": t_sample,
            "batch_s": t_batch, "batch_per_s": batch_rate,
            "baseline_candidates": len(sub), "baseline_s": t_base, "baseline_per_s": base_rate,
            "speedup": batch_rate / base_rate,
            "finite": k, "finite_fraction": k / n, "finite_wilson95": [lo, hi],
            "reasons": {REASONS[i]: int(r) for i, r in enumerate(reasons)},
            "baseline_finite_in_subset": int(np.isfinite(total).sum()),
            "agree_finite": agree_finite, "agree_reason": agree_reason,
            "max_abs_cost_difference": max_dcost,
        })
        print(f"{name:10s} {n:6d} cand  batch {batch_rate:9.0f}/s  baseline {base_rate:7.1f}/s "
              f"({len(sub)})  x{batch_rate / base_rate:6.0f}  finite {k / n:.3f}  "
              f"agree {agree_finite and agree_reason}", flush=True)
    # One whole default plan (sample + score + rank), the planner's per-pick cost.
    default = GraspConfig()
    plan_s = [time_best(lambda: plan_grasp(cloud, default, np.random.default_rng(seed),
                                           bins=bins), 1) for _ in range(repeats)]
    result = plan_grasp(cloud, default, np.random.default_rng(seed), bins=bins)
    return {
        "benchmark": "grasp", "quick": quick, "seed": seed, "points": len(cloud),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_avg_1min": os.getloadavg()[0]},
        "baseline_build_s": baseline_build, "samplers": rows,
        "plan_grasp_default": {"median_s": float(np.median(plan_s)), "repeats": len(plan_s),
                               "candidates": len(result.candidates), "status": result.status,
                               "counts": result.counts},
    }


def markdown(res: dict) -> str:
    lines = [
        f"Grasp scoring on a {res['points']}-point cloud (six objects on bin 0's floor, "
        f"synthetic analytic normals), seed {res['seed']}"
        f"{', quick run' if res['quick'] else ''}; 2-core shared machine "
        f"(1-min load {res['machine']['load_avg_1min']:.1f}).",
        "",
        "| sampler | candidates | batch (cand/s) | SceneGraph baseline (cand/s, n) | speed-up "
        "| finite cost (95% CI) | batch = baseline |",
        "|---|---:|---:|---:|---:|---|---|",
    ]
    for r in res["samplers"]:
        lo, hi = r["finite_wilson95"]
        agree = "yes" if r["agree_finite"] and r["agree_reason"] else "NO"
        lines.append(
            f"| {r['sampler']} | {r['candidates']} | {r['batch_per_s']:,.0f} | "
            f"{r['baseline_per_s']:,.1f} (n={r['baseline_candidates']}) | "
            f"{r['speedup']:,.0f}x | {r['finite_fraction']:.3f} ({lo:.3f}-{hi:.3f}) | {agree} |")
    p = res["plan_grasp_default"]
    lines += ["", f"`plan_grasp` with the default GraspConfig ({p['candidates']} candidates from "
              f"all three samplers, scored and ranked): median {1e3 * p['median_s']:.0f} ms over "
              f"{p['repeats']} runs, status {p['status']}."]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer candidates and baseline calls")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    res = run(args.quick, args.seed)
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "grasp.json").write_text(json.dumps(res, indent=1))
    md = markdown(res)
    (out / "grasp.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
