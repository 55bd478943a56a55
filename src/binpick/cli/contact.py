"""CLI subcommands of the contact area: ``wrench``, ``equilibrium`` and ``contact``.

Each prints a text result (so it runs headless) and, with --meshcat, draws it.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from binpick.cli.common import (
    add_viewer_options,
    int_from,
    make_meshcat_from_args,
    nonneg_float,
    nonneg_int,
    wait_for_viewer,
)
from binpick.io import write_text
from binpick.scene.contact_pair import SHAPE_CHOICES
from binpick.seeds import Stream

# Library modules are imported inside each command: loading them all (pydrake, scipy,
# pyarrow) costs about 0.9 s, which `binpick --help` and argument errors need not pay.


def _say(text: str) -> None:
    """CLI output (library modules log instead)."""
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:

    p = sub.add_parser("wrench", help="friction cones and wrench-cone projections, 1 and 2 "
                                      "contacts, at the contact and at the body frame")
    p.add_argument("--mu", type=nonneg_float, default=0.5, help="friction coefficient")
    p.add_argument("--edges", type=int_from(1, 1000), default=8, help="friction-cone edges")
    p.add_argument("--torsion", type=nonneg_float, default=0.005,
                   help="soft-finger torsional coefficient, m (for the two-contact grasp)")
    add_viewer_options(p)
    p.set_defaults(func=_wrench)

    p = sub.add_parser("equilibrium", help="solve a sphere pile's static equilibrium with "
                                           "Drake's StaticEquilibriumProblem")
    # No --scenario: the pile is library spheres in the default bin, built from these flags.
    p.add_argument("--seed", type=nonneg_int, default=None, help="the pile's seed")
    p.add_argument("--spheres", type=int_from(1, 100), default=3, help="number of spheres")
    p.add_argument("--mu", type=nonneg_float, default=0.5, help="friction coefficient")
    p.add_argument("--container", choices=("bin", "ground"), default="bin")
    p.add_argument("--solver", choices=("snopt", "ipopt"), default="snopt")
    p.add_argument("--tol", type=nonneg_float, default=1e-6,
                   help="complementarity tolerance on phi * f_n (N m)")
    p.add_argument("--drift-time", type=nonneg_float, default=1.0,
                   help="simulate this long (s) from the solution and report drift; 0 skips")
    add_viewer_options(p)
    p.set_defaults(func=_equilibrium)

    p = sub.add_parser("contact", help="two primitives in penetration: the contact and its force")
    p.add_argument("--shapes", nargs=2, choices=SHAPE_CHOICES, default=["box", "sphere"],
                   metavar="SHAPE", help=f"two of {', '.join(SHAPE_CHOICES)}")
    p.add_argument("--model", choices=("hydroelastic", "point"), default="hydroelastic")
    p.add_argument("--depth", type=nonneg_float, default=0.005, help="penetration, m")
    add_viewer_options(p)
    p.set_defaults(func=_contact)


def _finish_viewer(args, meshcat) -> None:
    if meshcat is None:
        return
    if args.record:

        write_text(args.record, meshcat.StaticHtml())
        _say(f"replay: {args.record}")
    wait_for_viewer(args)


# ----------------------------------------------------------------------- wrench


def _wrench(args: argparse.Namespace) -> int:
    from binpick.contact.closure import force_closure
    from binpick.contact.cones import ContactSet, contact_wrench_generators, project

    half = 0.05  # m, half-width of the demo body (a cube) along x
    one = ContactSet([[0.0, 0.0, -half]], [[0.0, 0.0, 1.0]], args.mu)
    pair = ContactSet([[half, 0.0, 0.0], [-half, 0.0, 0.0]], [[-1.0, 0, 0], [1.0, 0, 0]],
                      args.mu)
    soft = ContactSet(pair.p_FC, pair.n_F, args.mu, args.torsion)
    _say(f"friction cone: mu {args.mu}, half-angle {np.degrees(np.arctan(args.mu)):.1f} deg, "
          f"{args.edges} edges (inscribed)")
    rows = []
    for label, cs in (("one contact", one), ("two contacts", pair),
                      (f"two soft fingers (torsion {args.torsion} m)", soft)):
        for frame, p_FP in (("contact", cs.p_FC[0]), ("body", np.zeros(3))):
            W = contact_wrench_generators(cs, args.edges, p_FP)
            rank_f = np.linalg.matrix_rank(project(W, "force"), tol=1e-9)
            rank_t = np.linalg.matrix_rank(project(W, "torque"), tol=1e-9)
            rank = np.linalg.matrix_rank(W, tol=1e-9)
            rows.append((label, frame, len(W), rank_f, rank_t, rank, W))
        fc = force_closure(cs, edges=args.edges, p_FP=np.zeros(3), torque_scale=half)
        _say(f"{label}: force closure {fc.force_closure}, epsilon {fc.epsilon:.4f} "
              f"(torque / {half} m), rank {fc.rank}, {fc.solver}")
    _say(f"{'contacts':40s} {'about':8s} {'gens':>4s} {'rank f':>6s} {'rank tau':>8s} "
          f"{'rank':>4s}")
    for label, frame, k, rf, rt, r, _ in rows:
        _say(f"{label:40s} {frame:8s} {k:4d} {rf:6d} {rt:8d} {r:4d}")
    meshcat = make_meshcat_from_args(args)
    if meshcat is not None:
        _draw_wrench(meshcat, one, pair, args.edges, half)
    _finish_viewer(args, meshcat)
    return 0


def _draw_wrench(meshcat, one, pair, edges: int, half: float) -> None:
    from pydrake.geometry import Box, Rgba
    from pydrake.math import RigidTransform

    from binpick.contact.cones import contact_wrench_generators, friction_cone_edges, project
    from binpick.viz.contact import draw_arrows, draw_cone

    for name, cs, y in (("one_contact", one, 0.0), ("two_contacts", pair, 0.35)):
        root = f"/wrench/{name}"
        offset = np.array([0.0, y, 0.0])
        meshcat.SetObject(f"{root}/body", Box(2 * half, 2 * half, 2 * half),
                          Rgba(0.7, 0.7, 0.7, 0.3))
        meshcat.SetTransform(f"{root}/body", RigidTransform(offset))
        D = friction_cone_edges(cs.n_F, cs.mu, edges)
        for i, (p, d) in enumerate(zip(cs.p_FC, D)):
            draw_cone(meshcat, f"{root}/friction_cone_{i}", p + offset, d, 0.06)
        # Projections of the wrench cone about the body origin: forces (red), torques (blue).
        W = contact_wrench_generators(cs, edges, np.zeros(3))
        side = offset + np.array([0.15, 0.0, 0.0])
        draw_arrows(meshcat, f"{root}/force_projection", np.tile(side, (len(W), 1)),
                    project(W, "force"), 0.05, (1.0, 0.2, 0.2, 1.0))
        draw_arrows(meshcat, f"{root}/torque_projection_body",
                    np.tile(side + [0.15, 0, 0], (len(W), 1)), project(W, "torque"), 1.0,
                    (0.2, 0.2, 1.0, 1.0))


# ------------------------------------------------------------------ equilibrium


def _equilibrium(args: argparse.Namespace) -> int:
    from binpick.scene.static_equilibrium import (
        EquilibriumTolerances,
        centres,
        max_penetration,
        random_initial_q,
        simulate_drift,
        solve_pile,
        sphere_pile,
        sphere_scenario,
        verify_equilibrium,
    )

    scenario = sphere_scenario(args.spheres, args.mu, 0 if args.seed is None else args.seed)
    pile = sphere_pile(scenario, container=args.container)
    q0 = random_initial_q(pile, scenario.rng(Stream.EQUILIBRIUM_START))
    result = solve_pile(pile, q0, solver=args.solver,
                        tol=EquilibriumTolerances(complementarity=args.tol))
    _say(f"{args.spheres} spheres, mu {args.mu}, {args.container}, seed {scenario.seed}: "
          f"{result.status.value} ({result.message}) by {result.solver} in "
          f"{result.solve_time:.3f} s (setup {result.setup_time:.3f} s)")
    p = centres(pile, result.q)
    for i, (c, r, c0) in enumerate(zip(p, pile.radii, centres(pile, q0))):
        _say(f"  sphere {i}: r {r * 1e3:.1f} mm, centre {np.round(c, 4).tolist()} "
              f"(moved {np.linalg.norm(c - c0) * 1e3:.1f} mm from the sample)")
    names = {int(b.index()): f"sphere {i}" for i, b in enumerate(pile.bodies)}
    weight = float(pile.masses.sum() * 9.81)
    # The relaxed complementarity lets small forces act across gaps; show the ones that matter.
    shown = [w for w in result.wrenches if np.linalg.norm(w.F_Cb_W[3:]) > 0.01 * weight]
    _say(f"  {len(result.wrenches)} nonzero contact wrenches, {len(shown)} above 1% of the "
          "weight:")
    for w in shown:
        a, b = names.get(w.body_a, "world/bin"), names.get(w.body_b, "world/bin")
        _say(f"  contact {a} -> {b} at {np.round(w.p_WC, 4).tolist()}: "
              f"f {np.round(w.F_Cb_W[3:], 4).tolist()} N")
    _say(f"  weight {weight:.4f} N; penetration {max_penetration(pile, result.q) * 1e3:.3f} mm")
    check, contacts = verify_equilibrium(pile, result.q)
    _say(f"  independent check (contacts within 1 mm, exact friction cones): "
          f"{'holds' if check.in_equilibrium else 'does not hold'} "
          f"({0 if contacts is None else len(contacts)} contacts, {check.solver})")
    meshcat = make_meshcat_from_args(args)
    view = pile
    if meshcat is not None:
        from binpick.viz.contact import draw_arrows

        view = sphere_pile(scenario, container=args.container, meshcat=meshcat)
        context = view.diagram.CreateDefaultContext()
        view.plant.SetPositions(view.plant.GetMyMutableContextFromRoot(context), result.q)
        view.diagram.ForcedPublish(context)
        if shown:
            draw_arrows(meshcat, "/equilibrium/forces", [w.p_WC for w in shown],
                        [w.F_Cb_W[3:] for w in shown], 0.05)
    if args.drift_time > 0:
        drift = simulate_drift(view, result.q, args.drift_time)
        _say(f"  simulated {args.drift_time} s from the solution: max drift "
              f"{drift.max_displacement * 1e3:.2f} mm"
              + (" (blew up)" if drift.blew_up else ""))
    _finish_viewer(args, meshcat)
    return 0


# ---------------------------------------------------------------------- contact


def _contact(args: argparse.Namespace) -> int:
    from binpick.scene.contact_pair import contact_demo


    meshcat = make_meshcat_from_args(args)
    results, _ = contact_demo(args.shapes, args.model, args.depth, meshcat)
    _say(f"{args.shapes[1]} pressed {args.depth * 1e3:.1f} mm into a fixed {args.shapes[0]} "
          f"({args.model} contact):")
    n_point, n_hydro = results.num_point_pair_contacts(), results.num_hydroelastic_contacts()
    for i in range(n_point):
        info = results.point_pair_contact_info(i)
        pp = info.point_pair()
        _say(f"  point contact at {np.round(info.contact_point(), 4).tolist()}: depth "
              f"{pp.depth * 1e3:.2f} mm, force on B {np.round(info.contact_force(), 3).tolist()} N")
    for i in range(n_hydro):
        info = results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        F = info.F_Ac_W()
        _say(f"  hydroelastic patch: area {surface.total_area() * 1e4:.2f} cm^2, centroid "
              f"{np.round(surface.centroid(), 4).tolist()}, force "
              f"{np.round(F.translational(), 3).tolist()} N, moment "
              f"{np.round(F.rotational(), 4).tolist()} N m")
    if n_point + n_hydro == 0:
        _say("  no contact (depth 0 or the pair is filtered)")
    _finish_viewer(args, meshcat)
    return 0
