"""iiwa station benchmark: clearing runs of the `station` scenario, with their figures.

Each round drops a pile into bin 0 and lets the station clear it into bin 1
and back for ``--sim-time`` simulated seconds (binpick.experiments.clearing).
The summary (pick success with its Wilson interval, moved per simulated hour,
attempts and time to empty each direction, planning wall time, real-time
factor, outcomes by object) goes to benchmarks/results/station.{json,md}, each
row with the code version it ran on; attempt tables go to
results/station/<code version>/<run>/ and a killed run resumes there.

    python benchmarks/bench_station.py [--rounds 10] [--objects 10] [--sim-time 600]
                                       [--workers 2] [--set all] [--planner fsm|bt]
                                       [--ranker geometric|learned] [--min-p P]
                                       [--turnover SECONDS] [--set-field PATH=VALUE ...]

To compare the planners on the same seeds and the same machine load, run one
process per planner at the same time (each with ``--workers 1``).

The grasp post-checks are the scenario's own (all on by default).

A run replaces the saved row of the same settings and keeps the others, each
with its own code version.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import sys
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, describe  # noqa: E402
from binpick.experiments import dataset, metrics
from binpick.experiments.clearing import piles_emptied_text, run_clear_round, summarize_clearing
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.experiments.stats import wilson
from binpick.grasping.learned import shipped_model
from binpick.loader import load_scenario, replace_path, to_dict

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
RUNS = ROOT / "results" / "station"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--set", dest="object_set", default="all")
    ap.add_argument("--sim-time", type=float, default=600.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--planner", choices=("fsm", "bt"), default="fsm")
    ap.add_argument("--ranker", choices=("geometric", "learned"), default="geometric",
                    help="learned: the shipped model (src/binpick/grasping/trained)")
    ap.add_argument("--min-p", type=float, default=None,
                    help="the learned ranker's grasp.min_p_success (default: the scenario's)")
    ap.add_argument("--turnover", type=float, default=0.0, metavar="SECONDS",
                    help="add and retire objects every SECONDS (station.turnover; 0: off)")
    ap.add_argument("--set-field", action="append", default=[], metavar="PATH=VALUE",
                    help="override a scenario field, e.g. station.arm.speed_fraction=0.8 "
                         "(repeatable; named in the row's label)")
    args = ap.parse_args()
    code = code_version()
    scenario = replace_path(load_scenario("station"), "scene.objects.count", args.objects)
    scenario = replace_path(scenario, "scene.objects.set", args.object_set)
    scenario = replace_path(scenario, "station.sim_time", args.sim_time)
    scenario = replace_path(scenario, "station.planner.kind", args.planner)
    label = f"{args.objects} objects ({args.object_set}), {int(args.sim_time)} s"
    if args.rounds != 10:  # rows of other lengths keep their own line in the table
        label += f", {args.rounds} rounds"
    if args.planner != "fsm":
        label += f", {args.planner}"
    if args.ranker == "learned":
        scenario = replace_path(scenario, "grasp.ranker", "learned")
        scenario = replace_path(scenario, "grasp.model", str(shipped_model()))
        if args.min_p is not None:
            scenario = replace_path(scenario, "grasp.min_p_success", args.min_p)
        label += f", learned p >= {scenario.grasp.min_p_success:g}"
    if args.turnover > 0:
        scenario = replace_path(scenario, "station.turnover.interval", args.turnover)
        label += f", turnover every {args.turnover:g} s"
    for item in args.set_field:
        path, _, value = item.partition("=")
        scenario = replace_path(scenario, path, yaml.safe_load(value))
        label += f", {path.rsplit('.', 1)[-1]} {value}"
    scenario = scenario.validate()
    fields = "_".join(f.replace("=", "") for f in args.set_field)
    folder = RUNS / code["version"] / (f"{args.object_set}_{args.objects}obj_{args.rounds}r_"
                                       f"{int(args.sim_time)}s_seed{scenario.seed}_"
                                       f"{args.planner}_{args.ranker}_turnover{args.turnover:g}"
                                       + (f"_{fields}" if fields else ""))
    settings = RunSettings(to_dict(scenario), args.rounds, "station",
                           code_version=code["version"])
    t0 = time.perf_counter()
    rounds = run_rounds(settings, folder, run_clear_round, workers=args.workers,
                        resume=(folder / "run.json").exists(),
                        progress=lambda d, n, s: print(f"  round {d}/{n}: moved "
                                                       f"{s.get('moved', 0)}, stop "
                                                       f"{s.get('stop')}", flush=True))
    table = dataset.consolidate(folder)
    summary = summarize_clearing(rounds)
    summary.update(label=label, code=code, date=time.strftime("%Y-%m-%d"),
                   wall_total_s=time.perf_counter() - t0,
                   folder=str(folder.relative_to(ROOT)),
                   settings={"rounds": args.rounds, "objects": args.objects,
                             "planner": args.planner, "ranker": args.ranker,
                             "turnover_s": args.turnover,
                             "set": args.object_set, "sim_time_s": args.sim_time,
                             "fields": args.set_field,
                             "seed": scenario.seed},
                   attempt_rows=len(table), by_tier=metrics.outcomes_by_tier(table))
    RESULTS.mkdir(parents=True, exist_ok=True)
    saved_file = RESULTS / "station.json"
    with open(RESULTS / ".station.lock", "w") as lock:  # planners run side by side
        fcntl.flock(lock, fcntl.LOCK_EX)
        saved = json.loads(saved_file.read_text())["runs"] if saved_file.exists() else []
        runs = [r for r in saved if r.get("label") != label] + [summary]
        saved_file.write_text(json.dumps({"runs": runs}, indent=1))
        md = markdown(runs)
        (RESULTS / "station.md").write_text(md)
    print(md)
    return 0


def markdown(runs: list[dict]) -> str:
    lines = [
        "Station runs of the `station` scenario (piles dropped into bin 0, cleared into bin 1 "
        "and back); Wilson 95% intervals. Each row is one run, of the code it names.",
        "",
        "A whole pile is a direction that starts with every object in its source bin (a "
        "round's first, or one after a bin was emptied); emptied/ended, those cut by the "
        "clock named apart (\"-\": a run written before they were counted). Directions "
        "emptied counts every direction, also those that carry back the few objects just "
        "moved after the planner gave up on a bin.",
        "",
        "| run | rounds | pick success (95% CI) | moved | moved / sim h | whole piles emptied | "
        "attempts to empty a pile | directions emptied | pushes | drops | double | lost | "
        "planning s (median / p95) | RTF | sim min | rounds ended | code |",
        "|---|---:|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---|---:|---:|---|---|",
    ]
    for s in runs:
        ps = s["pick_success"]
        lines.append(
            f"| {s['label']} | {s['settings']['rounds']} | "
            f"{wilson(ps['successes'], ps['trials'])} | {s['moved']} | "
            f"{s['moved_per_sim_hour']:.0f} | {piles_emptied_text(s)} | "
            f"{', '.join(map(str, s.get('attempts_to_empty_pile', []))) or '-'} | "
            f"{s['directions_emptied']}/{s['directions']} | {s['pushes']} | "
            f"{s['drops']} | {s['double_picks']} | {s['lost']} | "
            f"{s['planning_wall_s']['median']:.2f} / {s['planning_wall_s']['p95']:.2f} | "
            f"{s['rtf']:.2f} | {s['sim_time_s'] / 60:.0f} | {_ends(s['stop'])} | "
            f"{describe(s['code'])} |")
    for s in runs:
        changed = (f" ({s['added']} objects added and {s['retired']} retired along the way)"
                   if s.get("added") or s.get("retired") else "")
        lines += ["", f"Picks of \"{s['label']}\" by the object they aimed at (nearest the "
                  f"pads at the start){changed}:", "", "| object | success / picks | outcomes |",
                  "|---|---|---|"]
        for name, counts in s["by_object"].items():
            outcomes = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
            lines.append(f"| {name} | {counts.get('success', 0)}/{sum(counts.values())} | "
                         f"{outcomes} |")
        if "directions_given_up" in s:
            left = ", ".join(f"{k} {v}" for k, v in s["left_when_given_up"].items()) or "-"
            lines += ["", f"Directions the planner ended with objects still in the source "
                      f"bin (a switch or a stop, not the clock): {s['directions_given_up']} of "
                      f"{s['directions']}; the objects left then: {left}."]
            if "too_wide_when_given_up" in s:
                wide = ", ".join(f"{k} {v}" for k, v in
                                 s["too_wide_when_given_up"].items()) or "none"
                lines[-1] += (f" Of those, lying wider than the open hand across every "
                              f"horizontal direction (no top-down grasp holds them as they "
                              f"lie): {wide}; whole piles given up with one such object "
                              f"left: {s['piles_given_up_too_wide']} of "
                              f"{s['piles'] - s['piles_emptied']}.")
        if s.get("by_tier"):
            tiers = "; ".join(f"{tier} {c.get('success', 0)}/{sum(c.values())}"
                              for tier, c in s["by_tier"].items())
            lines += ["", f"The same picks by the post-check tier of their grasp and the check "
                      f"that demoted it (0: passed every check): {tiers}."]
    return "\n".join(lines) + "\n"


def _ends(stops: list[str]) -> str:
    """How the rounds ended, e.g. "time 8, stuck 2"."""
    counts: dict[str, int] = {}
    for stop in stops:
        counts[stop or "?"] = counts.get(stop or "?", 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


if __name__ == "__main__":
    sys.exit(main())
