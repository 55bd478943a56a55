"""Settle wall time against object count, for hydroelastic and point contact.

For each (contact model, object count) it generates scenes from several
seeds of the default `clutter_3d` scenario and reports wall time, simulated
time, the quality report, and the cost per simulation step (the profile of
where settle time goes; for presettled piles, both phases' steps together).
The hydroelastic model also runs after the point-contact presettle
(scene.settle.presettle), with resting objects asleep (scene.settle.sleep), and
with both. Writes benchmarks/results/scene.json and scene.md.

    python benchmarks/bench_scene.py [--seeds 5] [--counts 5 10 20 40] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, describe  # noqa: E402
from binpick.experiments.stats import wilson
from binpick.loader import load_scenario, replace_path
from binpick.scene.drop import generate

RESULTS = Path(__file__).resolve().parent / "results"
# Each mode is a contact model, optionally after the point-contact presettle
# (scene.settle.presettle), whose pile the contact model then settles and judges, and
# optionally with resting objects asleep until all rest (scene.settle.sleep).
PRESETTLED, SLEEPING = ", presettled", ", sleeping"
HYDRO = "hydroelastic_with_fallback"
CONTACTS = (HYDRO, HYDRO + PRESETTLED, HYDRO + SLEEPING, HYDRO + PRESETTLED + SLEEPING,
            "point")
# 40 objects of the `all` set (about 19 L) overflow the bin's capacity check
# (14 L), so the largest pile uses the smaller procedural primitives.
LARGE_PILE, LARGE_SET = 40, "primitives"


def object_set(count: int) -> str:
    return LARGE_SET if count >= LARGE_PILE else "all"


def run(counts, seeds, contacts) -> dict:
    base = load_scenario("clutter_3d")
    rows = []
    for contact in contacts:
        for count in counts:
            runs = []
            for seed in range(seeds):
                scenario = replace_path(base, "scene.objects.count", count)
                scenario = replace_path(scenario, "scene.objects.set", object_set(count))
                scenario = replace_path(scenario, "physics.contact_model",
                                        contact.split(",")[0])
                scenario = replace_path(scenario, "scene.settle.presettle",
                                        PRESETTLED in contact)
                scenario = replace_path(scenario, "scene.settle.sleep", SLEEPING in contact)
                scenario = dataclasses.replace(scenario, seed=seed).validate()
                state = generate(scenario)
                q, t = state.quality, state.timings
                steps = t.sim_time / scenario.physics.time_step
                runs.append({
                    "seed": seed, "status": q.status, "at_rest": q.at_rest,
                    "passed": q.passed, "max_penetration_mm": 1e3 * q.max_penetration,
                    "lost": len(q.lost), "blew_up": q.blew_up,
                    "build_wall_s": t.build_wall, "settle_wall_s": t.simulate_wall,
                    "sim_time_s": t.sim_time, "ms_per_step": 1e3 * t.simulate_wall / steps,
                })
                print(f"{contact:27s} n={count:2d} seed={seed}: {q.status:12s} "
                      f"{t.total_wall:6.2f} s wall, {t.sim_time:4.2f} s sim, "
                      f"pen {1e3 * q.max_penetration:5.2f} mm", flush=True)
            finite_pen = [r["max_penetration_mm"] for r in runs if np.isfinite(
                r["max_penetration_mm"])]
            rows.append({
                "contact": contact, "objects": count, "set": object_set(count),
                "trials": len(runs),
                "median_total_wall_s": statistics.median(r["build_wall_s"] + r["settle_wall_s"]
                                                         for r in runs),
                "max_total_wall_s": max(r["build_wall_s"] + r["settle_wall_s"] for r in runs),
                "median_sim_time_s": statistics.median(r["sim_time_s"] for r in runs),
                "median_ms_per_step": statistics.median(r["ms_per_step"] for r in runs),
                "at_rest": dataclasses.asdict(wilson(sum(r["at_rest"] for r in runs),
                                                     len(runs))),
                "passed": dataclasses.asdict(wilson(sum(r["passed"] for r in runs), len(runs))),
                "median_penetration_mm": statistics.median(finite_pen) if finite_pen else None,
                "max_penetration_mm": max(finite_pen) if finite_pen else None,
                "objects_lost": sum(r["lost"] for r in runs),
                "blow_ups": sum(r["blew_up"] for r in runs),
                "runs": runs,
            })
    return {
        "benchmark": "scene settle", "code": code_version(), "scenario": "clutter_3d",
        "time_step_s": base.physics.time_step,
        "approximation": base.physics.discrete_contact_approximation,
        "machine": f"{platform.processor() or platform.machine()}, "
                   f"{__import__('os').cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"), "rows": rows,
    }


def _rate(d) -> str:
    return f"{d['successes']}/{d['trials']} [{100 * d['low']:.0f}, {100 * d['high']:.0f}]%"


def markdown(result: dict) -> str:
    lines = [
        f"Settle benchmark: `clutter_3d`, SAP ({result['approximation']}), time step "
        f"{1e3 * result['time_step_s']:.0f} ms, {result['machine']}, "
        f"{describe(result['code']) if 'code' in result else result['date']}. "
        "Rates are counts with Wilson 95% intervals.",
        "",
        "| contact | objects | set | median wall (s) | max wall (s) | median sim (s) | ms/step "
        "| at rest | passed quality | median / max pen. (mm) | lost | blow-ups |",
        "|---|---:|---|---:|---:|---:|---:|---|---|---|---:|---:|",
    ]
    for r in result["rows"]:
        pen = ("n/a" if r["median_penetration_mm"] is None
               else f"{r['median_penetration_mm']:.2f} / {r['max_penetration_mm']:.2f}")
        lines.append(
            f"| {r['contact']} | {r['objects']} | {r['set']} | {r['median_total_wall_s']:.2f} | "
            f"{r['max_total_wall_s']:.2f} | {r['median_sim_time_s']:.2f} | "
            f"{r['median_ms_per_step']:.2f} | {_rate(r['at_rest'])} | {_rate(r['passed'])} | "
            f"{pen} | {r['objects_lost']} | {r['blow_ups']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[5, 10, 20, 40])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--contacts", nargs="+", default=list(CONTACTS), choices=CONTACTS)
    p.add_argument("--quick", action="store_true", help="2 seeds, counts 5 and 20")
    args = p.parse_args()
    if args.quick:
        args.counts, args.seeds = [5, 20], 2
    result = run(args.counts, args.seeds, args.contacts)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "scene.json").write_text(json.dumps(result, indent=1))
    (RESULTS / "scene.md").write_text(markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    main()
