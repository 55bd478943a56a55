"""Grasp scoring speed and feasibility: the batch scorer vs a per-candidate SceneGraph baseline.

For each sampler (antipodal, raycast, curvature) on a 5,000-point synthetic
cloud of six objects on the floor of bin 0 (analytic normals), it measures:

- batch: candidates scored per second by ``binpick.grasping.scoring.score_candidates``
  over all sampled candidates;
- baseline: candidates per second of ``baseline_grasp.SceneGraphScorer`` (Drake
  HasCollisions + one ComputeSignedDistanceToPoint per cloud point) on a uniform
  random subset of the same candidates, in the same process;
- both timed the same way: after one warm-up call each (the one that gives the
  verdicts), the two alternate for the same number of repeats and each keeps
  its best (fastest) repeat; the speed-up of the medians is reported beside it;
- agreement of the two on that subset (finite/infinite verdicts, reasons, costs);
- the fraction of sampled candidates with finite cost, with a Wilson 95% interval.

Run: python benchmarks/bench_grasp.py [--quick]
Writes benchmarks/results/grasp.json and benchmarks/results/grasp.md; both record
the commit they ran on (see _provenance.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("BINPICK_DRAKE_MODELS", str(HERE.parents[1] / "shared" / "drake_models"))

from _provenance import code_version, describe  # noqa: E402
from baseline_grasp import SceneGraphScorer  # noqa: E402
from binpick.experiments.stats import wilson_interval as wilson  # noqa: E402
from binpick.grasping import samplers as S  # noqa: E402
from binpick.grasping.cost import CostReason, GraspScene  # noqa: E402
from binpick.grasping.scoring import plan_grasp, score_candidates  # noqa: E402
from binpick.grasping.synthetic import demo_pile, sample_shapes_cloud  # noqa: E402
from binpick.models.bins import station_bins  # noqa: E402
from binpick.perception.cloud import ProcessedCloud  # noqa: E402
from binpick.spec import BinSpec  # noqa: E402
from binpick.spec.grasp import GraspConfig  # noqa: E402

N_POINTS = 5000


def make_cloud(seed: int) -> tuple[ProcessedCloud, tuple]:
    bins = station_bins(BinSpec())
    rng = np.random.default_rng(seed)
    raw = sample_shapes_cloud(demo_pile(bins[0], rng), rng, int(1.4 * N_POINTS), floor_z=0.0)
    keep = np.sort(rng.choice(len(raw), size=N_POINTS, replace=False))
    return ProcessedCloud(raw.xyz[keep], raw.normals[keep], raw.curvature[keep]), bins


def sampler_config(target: int) -> GraspConfig:
    """Sampler counts that give roughly ``target`` candidates per sampler on these piles.

    The factors undo each sampler's losses: seeds with vertical normals (antipodal),
    rays without an antipodal hit (raycast), hands outside the approach cone (curvature).
    """
    c = GraspConfig()
    return dataclasses.replace(
        c, antipodal_samples=math.ceil(1.1 * target / c.antipodal_rotations),
        raycast_samples=math.ceil(2.5 * target / c.raycast_rotations),
        curvature_samples=math.ceil(2.5 * target / (c.curvature_rotations * c.curvature_depths)))


def plot_top_k(path: Path, seed: int) -> None:
    """Top-K outlines of the default plan on pile ``seed``, two views, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from binpick.models.gripper import WSG_50
    from binpick.viz.grasps import gripper_edges_W

    cloud, bins = make_cloud(seed)
    config = GraspConfig()
    res = plan_grasp(cloud, config, np.random.default_rng(seed), bins=bins)
    lo, hi = bins[0].inner_box_W(height_above_rim=0.1)
    fig = plt.figure(figsize=(11, 5))
    for k, (elev, azim) in enumerate(((55, -60), (8, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.scatter(*cloud.xyz.T, s=0.4, c=cloud.xyz[:, 2], cmap="Blues", alpha=0.5)
        for i in range(len(res.top)):
            start, end = gripper_edges_W(res.top.X_WG[i], WSG_50, config.opening)
            color = plt.cm.RdYlGn_r(i / max(len(res.top) - 1, 1))
            for a, b in zip(start.T, end.T):
                ax.plot(*np.c_[a, b], color=color, lw=0.9)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(hi - lo)
        ax.view_init(elev, azim)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle(f"top-{len(res.top)} grasps (green = lowest cost), status {res.status}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def time_alternating(fns: dict, repeats: int) -> dict[str, list[float]]:
    """Wall seconds of each of ``fns`` per repeat, the calls alternating so that all see
    the same machine load. Call each once before (the warm-up)."""
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t)
    return times


def run(quick: bool, seed: int) -> dict:
    target, n_base, repeats, piles = (3000, 15, 3, 1) if quick else (10000, 100, 5, 3)
    acc = {name: {"candidates": 0, "finite": 0, "batch_s": 0.0, "batch_median_s": 0.0,
                  "sample_s": 0.0, "baseline_candidates": 0, "baseline_s": 0.0,
                  "baseline_median_s": 0.0, "agree_finite": True,
                  "agree_reason": True, "max_abs_cost_difference": 0.0,
                  "reasons": dict.fromkeys(CostReason, 0)} for name in S.SAMPLER_FUNCTIONS}
    baseline_build = []
    plan_s, plan_runs = [], []
    for pile in range(piles):
        pile_seed = seed + pile
        cloud, bins = make_cloud(pile_seed)
        config = sampler_config(target)
        scene = GraspScene.build(cloud, bins)
        t = time.perf_counter()
        baseline = SceneGraphScorer(cloud, config, bins)
        baseline_build.append(time.perf_counter() - t)
        for name, sampler in S.SAMPLER_FUNCTIONS.items():
            a = acc[name]
            rng = np.random.default_rng([pile_seed, 1])
            t = time.perf_counter()
            X = sampler(scene, config, rng)
            a["sample_s"] += time.perf_counter() - t
            # The verdicts of both, which are also their warm-up calls.
            costs = score_candidates(X, scene, config)
            sub = np.sort(rng.choice(len(X), size=min(n_base, len(X)), replace=False))
            total, _, _, reason, _ = baseline.score_all(X[sub])
            times = time_alternating({
                "batch": lambda X=X, sc=scene, c=config: score_candidates(X, sc, c),
                "baseline": lambda X=X[sub], b=baseline: b.score_all(X)}, repeats)
            for key in ("batch", "baseline"):
                a[f"{key}_s"] += min(times[key])
                a[f"{key}_median_s"] += statistics.median(times[key])
            f = costs.finite[sub]
            a["agree_finite"] &= bool(np.array_equal(np.isfinite(total), f))
            a["agree_reason"] &= bool(np.array_equal(reason, costs.reason[sub]))
            a["max_abs_cost_difference"] = max(a["max_abs_cost_difference"], float(
                np.max(np.abs(total[f] - costs.total[sub][f]), initial=0.0)))
            a["candidates"] += len(X)
            a["finite"] += int(costs.finite.sum())
            a["baseline_candidates"] += len(sub)
            for reason, n in costs.reason_counts().items():
                a["reasons"][reason] += n
        # One whole default plan (sample + score + rank), the planner's per-pick cost.
        default = GraspConfig()
        for _ in range(repeats):
            t = time.perf_counter()
            result = plan_grasp(cloud, default, np.random.default_rng(pile_seed), bins=bins)
            plan_s.append(time.perf_counter() - t)
        plan_runs.append({"candidates": len(result.candidates), "status": result.status})
    rows = []
    for name, a in acc.items():
        k, n = a["finite"], a["candidates"]
        batch_rate = n / a["batch_s"]
        base_rate = a["baseline_candidates"] / a["baseline_s"]
        median_speedup = (n / a["batch_median_s"]) / (a["baseline_candidates"]
                                                      / a["baseline_median_s"])
        rows.append({
            "sampler": name, **{key: v for key, v in a.items() if key != "reasons"},
            "reasons": {r.value: n for r, n in a["reasons"].items()},
            "batch_per_s": batch_rate, "baseline_per_s": base_rate,
            "speedup": batch_rate / base_rate, "speedup_of_medians": median_speedup,
            "finite_fraction": k / n,
            "finite_wilson95": list(wilson(k, n)),
        })
        print(f"{name:10s} {n:6d} cand  batch {batch_rate:9.0f}/s  baseline {base_rate:7.1f}/s "
              f"({a['baseline_candidates']})  x{batch_rate / base_rate:6.0f}  finite {k / n:.3f}  "
              f"agree {a['agree_finite'] and a['agree_reason']}", flush=True)
    return {
        "benchmark": "grasp", "code": code_version(), "quick": quick, "seed": seed,
        "piles": piles, "points": N_POINTS, "repeats": repeats,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_avg_1min": os.getloadavg()[0]},
        "baseline_build_s": baseline_build, "samplers": rows,
        "plan_grasp_default": {"median_s": float(np.median(plan_s)), "runs": len(plan_s),
                               "per_pile": plan_runs},
    }


def markdown(res: dict) -> str:
    lines = [
        f"Grasp scoring on {res['piles']} pile(s) of six objects on bin 0's floor, each a "
        f"{res['points']}-point synthetic cloud with analytic normals (seeds {res['seed']}.."
        f"{res['seed'] + res['piles'] - 1}){', quick run' if res['quick'] else ''}; "
        f"{describe(res['code'])}; 2-core machine shared with other jobs (1-min load "
        f"{res['machine']['load_avg_1min']:.1f}). Batch: all candidates; baseline: a uniform "
        "random subset of the same candidates, same process. Both: best of "
        f"{res['repeats']} alternating repeats after a warm-up (speed-up of the medians "
        "in brackets).",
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
            f"{r['speedup']:,.0f}x ({r['speedup_of_medians']:,.0f}x) | "
            f"{r['finite_fraction']:.3f} ({lo:.3f}-{hi:.3f}) | {agree} |")
    p = res["plan_grasp_default"]
    cands = ", ".join(str(r["candidates"]) for r in p["per_pile"])
    status = ", ".join(r["status"] for r in p["per_pile"])
    lines += ["", f"`plan_grasp` with the default GraspConfig (sample with all three samplers, "
              f"score, rank, top-K; {cands} candidates per pile): median "
              f"{1e3 * p['median_s']:.0f} ms over {p['runs']} runs; status {status}."]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer candidates and baseline calls")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=HERE / "results",
                    help="folder for grasp.json, grasp.md and grasp_topk.png")
    args = ap.parse_args()
    res = run(args.quick, args.seed)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "grasp.json").write_text(json.dumps(res, indent=1))
    md = markdown(res)
    (out / "grasp.md").write_text(md)
    plot_top_k(out / "grasp_topk.png", args.seed)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
