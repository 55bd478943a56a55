"""``binpick clear``: the iiwa station clears a pile from one bin to the other and back."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from binpick.cli.common import (
    Progress,
    add_executor_options,
    add_ranker_options,
    add_scenario_options,
    add_viewer_options,
    int_from,
    make_meshcat_from_args,
    object_set_overrides,
    positive_float,
    positive_int,
    ranker_overrides,
    ray_options_from_args,
    scenario_from_args,
    wait_for_viewer,
)
from binpick.errors import ScenarioError
from binpick.io import check_writable, write_text
from binpick.loader import to_dict
from binpick.provenance import code_info

# Library modules are imported inside each command: loading them all (pydrake, scipy,
# pyarrow) costs about 0.9 s, which `binpick --help` and argument errors need not pay.


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:
    p = sub.add_parser("clear", help="the iiwa station clears a pile into the other bin and "
                                     "back, pushing when nothing can be grasped (a state "
                                     "machine or a behaviour tree plans)")
    add_scenario_options(p)
    p.add_argument("--objects", type=positive_int, default=None, help="objects in the pile")
    p.add_argument("--set", dest="object_set", default=None,
                   help="object set (ycb, primitives, all) or one object name")
    p.add_argument("--sim-time", type=positive_float, default=None,
                   help="simulated seconds per round (default: the scenario's station.sim_time)")
    p.add_argument("--rounds", type=int_from(1, 100_000), default=1,
                   help="piles (episodes) to run")
    add_executor_options(p, workers_default=1)
    add_ranker_options(p)
    p.add_argument("--planner", choices=("fsm", "bt"), default=None,
                   help="task planner: the state machine or the behaviour tree (default: "
                        "the scenario's station.planner.kind, fsm)")
    p.add_argument("--turnover", type=positive_float, default=None, metavar="SECONDS",
                   help="every SECONDS simulated, add new objects to the bin being cleared "
                        "and retire some from the other (station.turnover; default off)")
    p.add_argument("--turnover-set", default=None, metavar="SET",
                   help="the set (or object) the added objects are drawn from (default: "
                        "the scenario's station.turnover.objects, the families)")
    p.add_argument("--show-tree", action="store_true",
                   help="print the behaviour tree with each node's last status at the end "
                        "(with --planner bt)")
    add_viewer_options(p)
    p.add_argument("--out", default="results/clear", help="results folder")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from binpick.experiments import dataset
    from binpick.experiments.clearing import (
        clear_round,
        piles_emptied_text,
        run_clear_round,
        summarize_clearing,
    )
    from binpick.experiments.runner import RunSettings, run_rounds

    check_writable(args.record, "--record")
    overrides: dict[str, object] = {"scene.objects.count": args.objects,
                                    "station.sim_time": args.sim_time,
                                    "station.planner.kind": args.planner,
                                    "station.turnover.interval": args.turnover}
    if args.turnover_set is not None:
        overrides.update(object_set_overrides(args, args.turnover_set,
                                              "station.turnover.objects"))
    overrides.update(object_set_overrides(args))
    overrides.update(ranker_overrides(args))
    scenario = scenario_from_args(args, overrides, default="station")
    if args.show_tree and scenario.station.planner.kind != "bt":
        raise ScenarioError("--show-tree needs the behaviour tree: add --planner bt "
                            f"(station.planner.kind is {scenario.station.planner.kind!r})")
    out = Path(args.out)
    settings = RunSettings(to_dict(scenario), args.rounds, "station")
    meshcat = make_meshcat_from_args(args)
    live = args.executor == "local" and (args.workers == 1 or args.rounds == 1)
    if meshcat is not None and not live:
        _say("--meshcat and --record show one process: running the rounds one at a time")
        live = True
    t_wall = time.perf_counter()
    if live:
        bar = Progress("simulated", unit="s sim")

        def live_progress(t: float, total: float, tally: dict) -> None:
            bar(t, total)
            rtf = t / max(time.perf_counter() - t_wall, 1e-9)
            bar.note(f"moved {tally['moved']}, attempts {tally['attempts']}, "
                     f"pushes {tally['pushes']}, RTF {rtf:.2f}")

        def round_fn(_data: dict, r: int, folder: Path) -> dict:
            return clear_round(scenario, r, folder, meshcat=meshcat, record=args.record,
                               progress=live_progress)
        try:
            rounds = run_rounds(settings, out, round_fn, workers=1, resume=args.resume)
        finally:
            bar.close()
    else:
        bar = Progress("rounds", unit="rounds")
        try:
            rounds = run_rounds(settings, out, run_clear_round, workers=args.workers,
                                resume=args.resume, progress=lambda d, n, s: bar(d, n),
                                executor=args.executor, ray=ray_options_from_args(args))
        finally:
            bar.close()
    table = dataset.consolidate(out)
    summary = summarize_clearing(rounds)
    summary["settings"] = {"rounds": args.rounds, "objects": scenario.scene.objects.count,
                           "set": scenario.scene.objects.set, "seed": scenario.seed,
                           "sim_time_s": scenario.station.sim_time}
    summary["schema_version"] = dataset.SCHEMA_VERSION
    summary["code"] = code_info()
    write_text(out / "summary.json", json.dumps(summary, indent=1))
    rate = summary["pick_success"]
    lo, hi = rate["ci95"]
    pct = f"{100 * rate['rate']:.0f}%" if rate["trials"] else "n/a"
    n = summary['moved']
    _say(f"moved {n} object{'' if n == 1 else 's'} in {summary['sim_time_s']:.0f} s simulated "
         f"({summary['moved_per_sim_hour']:.0f}/h), pick success {pct} "
         f"[{100 * lo:.0f}, {100 * hi:.0f}] ({rate['successes']}/{rate['trials']}), "
         f"whole piles emptied {piles_emptied_text(summary)}, "
         f"{summary['pushes']} pushes, {summary['lost']} lost, RTF {summary['rtf']:.2f}, "
         f"stop: {', '.join(summary['stop'])}")
    if scenario.station.turnover.on:
        picks = ", ".join(f"{name} {c.get('success', 0)}/{sum(c.values())}"
                          for name, c in summary["by_object"].items())
        _say(f"turnover every {scenario.station.turnover.interval:g} s: {summary['added']} "
             f"objects added, {summary['retired']} retired; picks by object: {picks or '-'}")
    _say(f"{len(table)} attempts -> {out / dataset.TABLE_NAME}; summary -> "
         f"{out / 'summary.json'}")
    if args.record:
        _say(f"replay: {args.record}")
    if args.show_tree:
        for r in rounds:
            _say(f"round {r['round']}: the tree when it stopped ({r.get('stop')}); "
                 "+ success, x failure, > running, - halted")
            _say(r.get("tree") or "(no tree recorded)")
    for r in rounds:
        if r.get("stop") in ("needs_help", "stuck", "no_path_home") and r.get("stop_reason"):
            _say(f"round {r['round']} stopped {r['stop']}: {r['stop_reason']}")
    wait_for_viewer(args)
    return 0
