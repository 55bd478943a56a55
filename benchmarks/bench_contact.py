"""Contact benchmarks: StaticEquilibriumProblem vs drop-and-settle on the same sphere piles,
force-closure LP backends, analytic antipodal pairs vs a cloud sampler, the grasp
planner's samplers checked against the true object model, and the samplers' grasps
on an ellipsoid vs its analytic antipodal pairs.

    PYTHONPATH=src python benchmarks/bench_contact.py [--quick]

Writes benchmarks/results/contact.json and contact.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from binpick.contact.antipodal_analytic import (
    cloud_antipodal_pairs,
    ellipse,
    find_antipodal_pairs,
    sample_boundary,
    superellipsoid,
)
from binpick.contact.closure import ferrari_canny, force_closure
from binpick.contact.cones import ContactSet
from binpick.contact.model_grasp import FingerModel
from binpick.experiments.grasp_check import (
    PosedObject,
    check_planned_grasps,
    nearest_pair,
    random_grasps,
    rest_in_bin,
    summarise_checks,
)
from binpick.experiments.stats import wilson_interval as wilson
from binpick.models.bins import station_bins
from binpick.models.objects import ObjectSpec, Shape, make_object, solid_inertia
from binpick.scene.drop import generate
from binpick.scene.static_equilibrium import (
    max_penetration,
    poses_to_q,
    random_initial_q,
    simulate_drift,
    solve_pile,
    sphere_pile,
    sphere_scenario,
    verify_equilibrium,
)
from binpick.seeds import Stream
from binpick.spec import Scenario
from binpick.spec.execution import ExecutionSpec
from binpick.spec.grasp import GraspConfig

OUT = Path(__file__).resolve().parent / "results"
STAY_PUT = 5e-3  # m: a pile "stays put" if no sphere moves more than this in DRIFT_TIME
DRIFT_TIME = 1.0  # s
CHECK_OBJECTS = ("box", "cylinder", "sphere", "004_sugar_box", "005_tomato_soup_can")
NORMAL_NOISE = 0.1  # rad per tangent axis: roughly the error of estimated normals
ELLIPSOID = (0.045, 0.03, 0.022)  # m, semi-axes: widths 0.09, 0.06, 0.044 fit the WSG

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
        q0 = random_initial_q(pile, scenario.rng(Stream.EQUILIBRIUM_START))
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


def planned_vs_model(seeds, settings, torsion: float):
    """Each sampler alone on clouds of known objects resting in bin 0; top-K checked on the
    model for each (mu, normal noise) setting (the same objects and poses every time)."""
    bin0 = station_bins(Scenario().scene.bin)[0]
    closing_force = ExecutionSpec().closing_force
    out = {}
    for mu, noise in settings:
        fingers = FingerModel(mu=mu, torsion=torsion)
        checks = []
        for seed in seeds:
            for i, name in enumerate(CHECK_OBJECTS):
                rng = np.random.default_rng([seed, i])
                obj = rest_in_bin(name, make_object(name, rng), bin0, rng)
                checks += check_planned_grasps(obj, GraspConfig(), rng, fingers, bins=(bin0,),
                                               normal_noise=noise)
                checks.append(random_grasps(obj, GraspConfig().top_k, rng, fingers))
        objects: dict[str, dict[str, list[int]]] = {}
        for c in checks:
            kn = objects.setdefault(c.object, {}).setdefault(c.sampler, [0, 0])
            kn[0] += sum(g.analysis.force_closure for g in c.grasps)
            kn[1] += len(c.grasps)
        summary = summarise_checks(checks, closing_force)
        out[(mu, noise)] = dict(summary=summary, objects=objects)
        print(f"planned vs model, mu {mu}, normal noise {noise} rad: " + "; ".join(
            f"{s.sampler} closure {s.closure}" for s in summary), flush=True)
    return out, closing_force


def ellipsoid_vs_analytic(seeds, mu: float, torsion: float):
    """The samplers' top grasps on an ellipsoid cloud vs the ellipsoid's analytic pairs."""
    a, b, c = ELLIPSOID
    res = find_antipodal_pairs(superellipsoid(a, b, c, 1), starts=12)
    shape = Shape("ellipsoid", ELLIPSOID)
    spec = ObjectSpec("ellipsoid", 0.1, solid_inertia(shape, 0.1), (shape,))
    fingers = FingerModel(mu=mu, torsion=torsion)
    rows: dict[str, dict] = {}
    for seed in seeds:
        rng = np.random.default_rng(seed)
        X = RigidTransform(RollPitchYaw(0.0, 0.0, rng.uniform(-np.pi, np.pi)),
                           [0.0, 0.0, 0.1]).GetAsMatrix4()
        pairs_W = np.array([[X[:3, :3] @ p.p1 + X[:3, 3], X[:3, :3] @ p.p2 + X[:3, 3]]
                            for p in res.pairs])
        obj = PosedObject("ellipsoid", spec, X)  # in free space, seen from above
        checks = check_planned_grasps(obj, GraspConfig(), rng, fingers)
        checks.append(random_grasps(obj, GraspConfig().top_k, rng, fingers))
        for ch in checks:
            row = rows.setdefault(ch.sampler, dict(grasps=0, ok=0, closure=0, dist=[], angle=[],
                                                   nearest=[0] * len(res.pairs)))
            ok = [g for g in ch.grasps if g.analysis.status == "ok"]
            row["grasps"] += len(ch.grasps)
            row["ok"] += len(ok)
            row["closure"] += sum(g.analysis.force_closure for g in ok)
            if ok:
                d, ang, k = nearest_pair(np.array([g.analysis.p_WC for g in ok]), pairs_W)
                row["dist"] += d.tolist()
                row["angle"] += ang.tolist()
                for j in k:
                    row["nearest"][int(j)] += 1
    return dict(pairs=[(p.kind, p.width) for p in res.pairs], analytic_time=res.solve_time,
                analytic_converged=res.converged, analytic_starts=res.starts, mu=mu,
                rows=rows)


def _rate(r) -> str:
    return f"{r.successes}/{r.trials} [{r.low:.2f}, {r.high:.2f}]"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    seeds = range(3 if args.quick else 10)
    rows = piles(seeds, 3, 0.5)
    summary = summarise(rows)
    speed = closure_speed(20 if args.quick else 100)
    anti = antipodal_vs_cloud(300 if args.quick else 600, 0.2)
    scenario_mu = Scenario().physics.static_friction
    torsion = FingerModel().torsion
    check_seeds = range(2 if args.quick else 10)
    settings = ((0.5, 0.0), (scenario_mu, 0.0), (scenario_mu, NORMAL_NOISE))
    planned, closing_force = planned_vs_model(check_seeds, settings, torsion)
    ell_seeds = range(2 if args.quick else 6)
    ell = ellipsoid_vs_analytic(ell_seeds, 0.5, torsion)
    OUT.mkdir(parents=True, exist_ok=True)
    planned_json = {
        f"mu={mu},normal_noise={noise}": dict(
            summary=[dict(s.__dict__, antipodal=s.antipodal.__dict__, closure=s.closure.__dict__,
                          holds=s.holds.__dict__) for s in v["summary"]],
                      objects=v["objects"])
        for (mu, noise), v in planned.items()}
    (OUT / "contact.json").write_text(json.dumps(
        dict(piles=rows, summary=summary, closure_speed=speed, antipodal=anti,
             spheres=3, mu=0.5, drift_time=DRIFT_TIME, stay_put_m=STAY_PUT,
             planned_vs_model=dict(objects=CHECK_OBJECTS, seeds=len(check_seeds),
                                   torsion=torsion, closing_force=closing_force,
                                   by_mu=planned_json),
             ellipsoid=dict(ell, semi_axes=ELLIPSOID)), indent=2))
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
    lines += ["", f"Planned grasps checked on the true model: {', '.join(CHECK_OBJECTS)} "
                  f"(primitives with random sizes) resting on a random face in bin 0, "
                  f"{len(check_seeds)} seeds each; a {GraspConfig().top_k}-grasp plan per "
                  f"sampler on a 1500-point cloud with analytic normals (faces to the floor "
                  f"hidden). Contacts: the closing line through the pads' centre. Soft fingers "
                  f"(torsion {torsion * 1e3:.0f} mm). Normal noise: each cloud normal tilted "
                  f"by a tangent Gaussian of that many degrees per axis. 'holds' = the weight "
                  f"is held with no finger pushing over {closing_force:.0f} N (the rig's "
                  f"closing force). "
                  f"'random' = uniformly random closing lines within 1 cm of the centre of "
                  f"mass. mu {scenario_mu} is the scenario's friction.", "",
              "| sampler | mu | normal noise deg | plans (no grasp) | antipodal (n, Wilson 95%) "
              "| force closure | holds weight | median epsilon | median squeeze N |",
              "|---|---|---|---|---|---|---|---|---|"]
    for (mu, noise), v in planned.items():
        for s in v["summary"]:
            noise_deg = f"{np.degrees(noise):.0f}" if s.sampler != "random" else "-"
            lines.append(f"| {s.sampler} | {mu} | {noise_deg} | {s.plans} ({s.no_grasp}) | "
                         f"{_rate(s.antipodal)} | {_rate(s.closure)} | {_rate(s.holds)} | "
                         f"{s.median_epsilon:.3f} | {s.median_squeeze:.2f} |")
    samplers = [s.sampler for s in planned[(scenario_mu, 0.0)]["summary"]]
    lines += ["", f"Force closure by object at mu {scenario_mu} (closed / checked):", "",
              "| object | " + " | ".join(samplers) + " |",
              "|---|" + "---|" * len(samplers)]
    for obj_name, d in planned[(scenario_mu, 0.0)]["objects"].items():
        lines.append(f"| {obj_name} | " + " | ".join(
            f"{d[smp][0]}/{d[smp][1]}" for smp in samplers) + " |")
    widths = " / ".join(f"{w * 1e3:.0f}" for _, w in ell["pairs"])
    lines += ["", f"Ellipsoid, semi-axes {' x '.join(f'{v * 1e3:.0f}' for v in ELLIPSOID)} mm, "
                  f"in free space at a random yaw ({len(ell_seeds)} seeds): "
                  f"analytic pairs (widths {widths} mm; "
                  f"{', '.join(k for k, _ in ell['pairs'])}) from superellipsoid n=1 in "
                  f"{ell['analytic_time']:.2f} s ({ell['analytic_converged']}/"
                  f"{ell['analytic_starts']} starts converged). Distance: mean of the two "
                  f"model contacts' distances to the nearest analytic pair; angle: between the "
                  f"contact line and that pair's line; closure at mu {ell['mu']}.", "",
              "| sampler | grasps (contacts found) | median / max distance mm | "
              f"median / max angle deg | nearest pair ({widths} mm) | force closure |",
              "|---|---|---|---|---|---|"]
    for name, r in ell["rows"].items():
        d, ang = np.array(r["dist"]) * 1e3, np.degrees(r["angle"])
        lo, hi = wilson(r["closure"], r["grasps"])
        dist = f"{np.median(d):.1f} / {d.max():.1f}" if len(d) else "n/a"
        angle = f"{np.median(ang):.1f} / {ang.max():.1f}" if len(ang) else "n/a"
        lines.append(f"| {name} | {r['grasps']} ({r['ok']}) | {dist} | {angle} | "
                     f"{' / '.join(map(str, r['nearest']))} | "
                     f"{r['closure']}/{r['grasps']} [{lo:.2f}, {hi:.2f}] |")
    (OUT / "contact.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
