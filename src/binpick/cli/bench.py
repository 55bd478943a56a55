"""CLI subcommand of the experiments area: ``binpick bench``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from binpick.cli.common import (
    Progress,
    add_executor_options,
    add_ranker_options,
    add_scenario_options,
    int_from,
    object_set_overrides,
    positive_int,
    ranker_overrides,
    ray_options_from_args,
    scenario_from_args,
)
from binpick.io import write_text
from binpick.loader import to_dict
from binpick.provenance import code_info
from binpick.spec.grasp import PRIMARY_SAMPLERS, SAMPLERS  # light: no pydrake

# Library modules are imported inside each command: loading them all (pydrake, scipy,
# pyarrow) costs about 0.9 s, which `binpick --help` and argument errors need not pay.


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:

    p = sub.add_parser("bench", help="clutter-removal benchmark: rounds of piles cleared by "
                                     "grasps in physics, with success rates")
    add_scenario_options(p)
    p.add_argument("--rounds", type=int_from(1, 100_000), default=40, help="piles to clear")
    p.add_argument("--objects", type=positive_int, default=None, help="objects per pile")
    p.add_argument("--set", dest="object_set", default=None,
                   help="object set (ycb, primitives, all) or one object name")
    p.add_argument("--sampler", choices=SAMPLERS + ("all",), default=None,
                   help="grasp sampler (default: the scenario's grasp.samplers; all: "
                        f"{', '.join(PRIMARY_SAMPLERS)}); grasp.fallback_samplers still run "
                        "when it finds no feasible grasp")
    add_ranker_options(p)
    add_executor_options(p, workers_default=2)
    p.add_argument("--out", default="results/bench", help="results folder")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from binpick.experiments import dataset, metrics
    from binpick.experiments.clutter import run_round
    from binpick.experiments.runner import RunSettings, run_rounds

    overrides: dict[str, object] = {"scene.objects.count": args.objects}
    overrides.update(object_set_overrides(args))
    if args.sampler is not None:
        overrides["grasp.samplers"] = (PRIMARY_SAMPLERS if args.sampler == "all"
                                       else (args.sampler,))
    overrides.update(ranker_overrides(args))
    scenario = scenario_from_args(args, overrides, default="clutter_bench")
    out = Path(args.out)
    settings = RunSettings(to_dict(scenario), args.rounds, ",".join(scenario.grasp.samplers))

    bar = Progress("rounds", unit="rounds")
    tally = {"attempts": 0, "successes": 0}

    def progress(done: int, total: int, summary: dict) -> None:
        tally["attempts"] += summary["attempts"]
        tally["successes"] += summary.get("successes", 0)
        bar(done, total)
        if tally["attempts"]:
            bar.note(f"GSR {100 * tally['successes'] / tally['attempts']:.0f}%")

    try:
        rounds = run_rounds(settings, out, run_round, workers=args.workers,
                            resume=args.resume, progress=progress, executor=args.executor,
                            ray=ray_options_from_args(args))
    finally:
        bar.close()
    table = dataset.consolidate(out)
    summary = metrics.summarize(table, rounds)
    summary["settings"] = {"rounds": args.rounds, "objects": scenario.scene.objects.count,
                           "set": scenario.scene.objects.set, "sampler": settings.sampler,
                           "seed": scenario.seed, "ranker": scenario.grasp.ranker,
                           "model": scenario.grasp.model}
    summary["schema_version"] = dataset.SCHEMA_VERSION
    summary["code"] = code_info()
    write_text(out / "summary.json", json.dumps(summary, indent=1))
    label = (f"{settings.sampler}, {scenario.scene.objects.count} objects "
             f"({scenario.scene.objects.set})")
    write_text(out / "summary.md", metrics.markdown(label, summary))
    _say(metrics.markdown(label, summary))
    _say(f"{len(table)} attempts -> {out / dataset.TABLE_NAME}")
    return 0
