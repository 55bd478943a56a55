"""Contact benchmarks: StaticEquilibriumProblem vs drop-and-settle on the same sphere piles,
force-closure LP backends, and analytic antipodal pairs vs a cloud sampler.

    PYTHONPATH=src python benchmarks/bench_contact.py [--quick]

Writes benchmarks/results/contact.json and contact.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from binpick.contact.antipodal_analytic import (
    cloud_antipodal_pairs,
    ellipse,
    find_antipodal_pairs,
    sample_boundary,
)
from binpick.contact.closure import ferrari_canny, force_closure
from binpick.contact.cones import ContactSet
from binpick.contact.drake_equilibrium import (
    max_penetration,
    poses_to_q,
    random_initial_q,
    simulate_drift,
    solve_pile,
    sphere_pile,
    sphere_scenario,
    verify_equilibrium,
)
from binpick.experiments.stats import wilson_interval as wilson
from binpick.scene.drop import generate

OUT = Path(__file__).resolve().parent / "results"
STAY_PUT = 5e-3  # m: a pile "stays put" if no sphere moves more than this in DRIFT_TIME
DRIFT_TIME = 1.0  # s




def _quat(R):
    from pydrake.math import RotationMatrix

    return RotationMatrix(R).ToQuaternion().wxyz()


def piles(seeds, count: int, mu: float):
    rows = []
    for seed in seeds:
        scenario = sphere_scenario(count, mu, seed)
        pile = sphere_pile(scenario)
        # Drop-and-settle: the project's generator on the identical scenario.
        t0 = time.perf_counter()
        state = generate(scenario)
        drop_wall = time.perf_counter() - t0
        q_drop = poses_to_q(pile, state.X_WO[:, :3, 3],
                            np.array([_quat(X[:3, :3]) for X in state.X_WO]))
        drop_drift = simulate_drift(pile, q_drop, DRIFT_TIME)
        rows.append(dict(method="drop_and_settle", seed=seed, wall=drop_wall,
                         success=state.quality.status == "ok", status=state.quality.status,
                         penetration=float(state.quality.max_penetration),
                         drift=drop_drift.max_displacement))
        # StaticEquilibriumProblem from a random sample in the same bin.
        q0 = random_initial_q(pile, scenario.rng(7))
        t0 = time.perf_counter()
        res = solve_pile(pile, q0)
        eq_wall = time.perf_counter() - t0
        check, _ = verify_equilibrium(pile, res.q)
        pen = max_penetration(pile, res.q)
        drift = simulate_drift(pile, res.q, DRIFT_TIME)
        rows.append(dict(method="static_equilibrium", seed=seed, wall=eq_wall,
                         solver_success=res.success, status=res.message,
                         verified=check.in_equilibrium,
                         success=bool(res.success and check.in_equilibrium
                                      and pen <= scenario.scene.max_penetration),
                         penetration=float(pen), drift=drift.max_displacement))
        print(f"seed {seed}: drop {drop_wall:.2f} s ok={rows[-2]['success']} "
              f"drift {drop_drift.max_displacement * 1e3:.1f} mm | equilibrium {eq_wall:.2f} s "
              f"solver={res.success} verified={check.in_equilibrium} pen {pen * 1e3:.2f} mm "
              f"drift {drift.max_displacement * 1e3:.1f} mm", flush=True)
    return rows


def summarise(rows):
    out = []
    for method in ("drop_and_settle", "static_equilibrium"):
        rs = [r for r in rows if r["method"] == method]
        n = len(rs)
        k = sum(r["success"] for r in rs)
        put = sum(r["drift"] <= STAY_PUT for r in rs)
        out.append(dict(method=method, n=n, success=k, success_ci=wilson(k, n),
                        stays_put=put, stays_put_ci=wilson(put, n),
                        median_wall=float(np.median([r["wall"] for r in rs])),
                        max_penetration_mm=1e3 * max(r["penetration"] for r in rs),
                        median_drift_mm=1e3 * float(np.median([r["drift"] for r in rs])),
                        max_drift_mm=1e3 * max(r["drift"] for r in rs)))
    return out


def closure_speed(reps: int):
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    cs = ContactSet(0.05 * v, -v, 0.5)
    times = {}
    for backend in ("drake", "scipy"):
        t0 = time.perf_counter()
        for _ in range(reps):
            assert force_closure(cs, backend=backend).force_closure
        times[backend] = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        ferrari_canny(cs)
    times["epsilon_qhull"] = (time.perf_counter() - t0) / reps
    return times


def antipodal_vs_cloud(points: int, mu: float):
    shape = ellipse(0.06, 0.03)
    res = find_antipodal_pairs(shape, starts=36)
    xyz, normals = sample_boundary(shape, points, np.random.default_rng(0))
    t0 = time.perf_counter()
    pairs = cloud_antipodal_pairs(xyz, normals, mu)
    cloud_time = time.perf_counter() - t0
    P1, P2 = xyz[pairs[:, 0]], xyz[pairs[:, 1]]
    near = []
    for p in res.pairs:  # distance of each cloud pair to this analytic pair (either order)
        d = np.minimum(np.linalg.norm(P1 - p.p1, axis=1) + np.linalg.norm(P2 - p.p2, axis=1),
                       np.linalg.norm(P1 - p.p2, axis=1) + np.linalg.norm(P2 - p.p1, axis=1))
        near.append(d)
    dmin = np.min(near, axis=0) if near else np.full(len(pairs), np.inf)
    return dict(analytic_pairs=[(p.kind, p.width) for p in res.pairs],
                analytic_time=res.solve_time, cloud_points=points, cloud_pairs=int(len(pairs)),
                cloud_time=cloud_time, mu=mu,
                median_dist_to_analytic_mm=1e3 * float(np.median(dmin)) if len(pairs) else None,
                frac_within_10mm=float(np.mean(dmin <= 0.01)) if len(pairs) else None)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    seeds = range(3 if args.quick else 10)
    rows = piles(seeds, 3, 0.5)
    summary = summarise(rows)
    speed = closure_speed(20 if args.quick else 100)
    anti = antipodal_vs_cloud(300 if args.quick else 600, 0.2)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "contact.json").write_text(json.dumps(
        dict(piles=rows, summary=summary, closure_speed=speed, antipodal=anti,
             spheres=3, mu=0.5, drift_time=DRIFT_TIME, stay_put_m=STAY_PUT), indent=2))
    drop, eq = summary
    lines = [
        f"Sphere piles: 3 library spheres, mu 0.5, the station bin; seeds 0..{len(seeds) - 1}.",
        "",
        "| method | success (n, Wilson 95%) | stays put after 1 s (<= 5 mm) | median wall s "
        "| max penetration mm | median / max drift mm |",
        "|---|---|---|---|---|---|",
    ]
    for s in summary:
        lo, hi = s["success_ci"]
        plo, phi = s["stays_put_ci"]
        lines.append(f"| {s['method']} | {s['success']}/{s['n']} [{lo:.2f}, {hi:.2f}] | "
                     f"{s['stays_put']}/{s['n']} [{plo:.2f}, {phi:.2f}] | "
                     f"{s['median_wall']:.2f} | {s['max_penetration_mm']:.2f} | "
                     f"{s['median_drift_mm']:.1f} / {s['max_drift_mm']:.1f} |")
    lines += ["", f"Static equilibrium / drop-and-settle median wall time: "
                  f"{eq['median_wall'] / drop['median_wall']:.2f}x", "",
              "| force closure (4 contacts) | time per call ms | ratio to scipy |", "|---|---|---|"]
    for k, v in speed.items():
        lines.append(f"| {k} | {v * 1e3:.2f} | {v / speed['scipy']:.2f} |")
    lines += ["", f"Ellipse 0.06 x 0.03 m: analytic pairs {anti['analytic_pairs']} in "
                  f"{anti['analytic_time']:.2f} s; cloud sampler ({anti['cloud_points']} points, "
                  f"mu {anti['mu']}): {anti['cloud_pairs']} pairs in {anti['cloud_time'] * 1e3:.1f}"
                  f" ms, median distance to an analytic pair "
                  f"{anti['median_dist_to_analytic_mm']:.1f} mm, "
                  f"{100 * anti['frac_within_10mm']:.0f}% within 10 mm."]
    (OUT / "contact.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
