"""CLI subcommands of the learning area: ``binpick data`` and ``binpick train``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from binpick.cli.common import (
    Progress,
    add_executor_options,
    add_scenario_options,
    int_from,
    object_set_overrides,
    positive_int,
    ray_options_from_args,
    scenario_from_args,
)
from binpick.io import write_text
from binpick.loader import to_dict
from binpick.provenance import code_info


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:
    p = sub.add_parser("data", help="labelled grasps for learning: many candidates of each "
                                    "pile state tried in physics from the same start")
    add_scenario_options(p)
    p.add_argument("--piles", type=int_from(1, 1_000_000), default=20,
                   help="piles to label (each is a round: its own seed)")
    p.add_argument("--objects", type=positive_int, default=None, help="objects per pile")
    p.add_argument("--set", dest="object_set", default=None,
                   help="object set (ycb, primitives, all) or one object name")
    p.add_argument("--stages", type=int_from(1, 1000), default=None,
                   help="pile states per pile (labelling.stages)")
    for name, what in (("top", "best-ranked distinct candidates"),
                       ("spread", "candidates spread over the remaining ranks"),
                       ("random", "random feasible candidates")):
        p.add_argument(f"--{name}", type=int_from(0, 10_000), default=None,
                       help=f"{what} per stage (labelling.{name})")
    p.add_argument("--no-freeze", action="store_true",
                   help="simulate every object (default: weld those out of the gripper's reach)")
    add_executor_options(p, workers_default=2)
    p.add_argument("--out", default="results/data", help="results folder")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    p.set_defaults(func=run_data)

    p = sub.add_parser("train", help="train a grasp-success model on labelled grasps "
                                     "(the [learn] extra)")
    p.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="folders written by binpick data")
    p.add_argument("--out", default="model", help="the model's folder")
    p.add_argument("--seed", type=int_from(0, 2**31 - 1), default=0,
                   help="the split's and the learner's seed")
    p.add_argument("--validation", type=float, default=0.2,
                   help="fraction of the piles (by pile seed) held out for validation")
    p.add_argument("--limit", type=positive_int, default=None,
                   help="train on at most this many labelled grasps (a learning curve's point)")
    p.set_defaults(func=run_train)


def run_data(args: argparse.Namespace) -> int:
    from binpick.experiments import dataset
    from binpick.experiments.labelling import label_round, markdown, summarize
    from binpick.experiments.runner import RunSettings, run_rounds

    overrides: dict[str, object] = {"scene.objects.count": args.objects,
                                    "labelling.stages": args.stages, "labelling.top": args.top,
                                    "labelling.spread": args.spread,
                                    "labelling.random": args.random}
    if args.no_freeze:
        overrides["labelling.freeze_far"] = False
    overrides.update(object_set_overrides(args))
    scenario = scenario_from_args(args, overrides, default="clutter_bench")
    out = Path(args.out)
    settings = RunSettings(to_dict(scenario), args.piles, "labelling")
    bar = Progress("piles", unit="piles")
    tally = {"labels": 0}
    t0 = time.perf_counter()

    def progress(done: int, total: int, summary: dict) -> None:
        tally["labels"] += summary["labels"]
        bar(done, total)
        bar.note(f"{tally['labels']} labels")

    try:
        rounds = run_rounds(settings, out, label_round, workers=args.workers,
                            resume=args.resume, progress=progress, executor=args.executor,
                            ray=ray_options_from_args(args))
    finally:
        bar.close()
    table = dataset.consolidate(out)
    summary = summarize(table, rounds, wall_s=time.perf_counter() - t0, workers=args.workers)
    summary["settings"] = {"piles": args.piles, "objects": scenario.scene.objects.count,
                           "set": scenario.scene.objects.set, "seed": scenario.seed,
                           "labelling": to_dict(scenario.labelling)}
    summary["schema_version"] = dataset.SCHEMA_VERSION
    summary["code"] = code_info()
    write_text(out / "summary.json", json.dumps(summary, indent=1))
    text = markdown(summary)
    write_text(out / "summary.md", text)
    _say(text)
    _say(f"{len(table)} labelled grasps -> {out / dataset.TABLE_NAME}")
    return 0


def run_train(args: argparse.Namespace) -> int:
    from binpick.errors import ScenarioError
    from binpick.experiments.training import read_labelled, train_model

    if not 0.0 < args.validation < 1.0:
        raise ScenarioError(f"--validation {args.validation}; expected a fraction in (0, 1)")
    card = train_model(read_labelled([Path(d) for d in args.data]), Path(args.out),
                       seed=args.seed, validation=args.validation, limit=args.limit)
    from binpick.viz.learning import save_training_figure

    save_training_figure(card, Path(args.out) / "training.png")
    _say(card.markdown())
    _say(f"model -> {Path(args.out)}")
    return 0
