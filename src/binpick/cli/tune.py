"""``binpick tune``: search physics parameters until a small scene ends as its target says."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from binpick.cli.common import (
    Progress,
    add_viewer_options,
    int_from,
    make_meshcat_from_args,
    wait_for_viewer,
)


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:
    p = sub.add_parser("tune", help="the simulator-tuning lab: search physics parameters "
                                    "for a small scene's target final state (binpick tune "
                                    "--list)")
    p.add_argument("task", nargs="?", help="a shipped task (scenarios/tune/) or a YAML path")
    p.add_argument("--list", action="store_true", help="list the shipped tasks")
    p.add_argument("--method", choices=("grid", "random"), default="grid",
                   help="a grid of the task's points per parameter, or seeded random samples")
    p.add_argument("--samples", type=int_from(1, 100_000), default=50,
                   help="parameter sets of --method random")
    p.add_argument("--seed", type=int_from(0, 2**31 - 1), default=0,
                   help="seed of --method random")
    p.add_argument("--out", default=None, help="results folder (default results/tune/TASK)")
    p.add_argument("--resume", action="store_true", help="continue a killed search in --out")
    add_viewer_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from binpick.errors import ScenarioError
    from binpick.experiments.tuning import best_of, search, sensitivity, simulate, time_step_study
    from binpick.loader import load_task, task_names
    from binpick.report.tuning import write_report

    if args.list or not args.task:
        if not args.list:
            raise ScenarioError("binpick tune needs a TASK: one of "
                                f"{', '.join(task_names())}, or a YAML path")
        for name in task_names():
            task = load_task(name)
            _say(f"{name}: {' '.join(task.description.split())}")
        return 0
    task = load_task(args.task)
    out = Path(args.out or f"results/tune/{task.name}")
    bar = Progress("evaluations", unit="runs")
    try:
        runs = search(task, out, method=args.method, samples=args.samples, seed=args.seed,
                      resume=args.resume, progress=lambda d, n, r: bar(d, n))
    finally:
        bar.close()
    best = best_of(task, runs)
    _say(f"{len(runs)} evaluations, {sum(r.met for r in runs)} met the target; best: "
         + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in best.params.items()))
    base = {p.name: best.params[p.name] for p in task.parameters}
    at_each_step = {k: v for k, v in base.items() if k != "time_step"}
    report = write_report(task, out, runs, best, sensitivity(task, base),
                          time_step_study(task, at_each_step))
    if best.met:
        _say("the best parameters meet the target")
    elif math.isfinite(best.error):
        _say(f"target not met: the best found ends {100 * best.error:.1f} cm from it")
    else:
        _say("target not met: every parameter set tried was unstable or left the scene")
    _say(f"report: {report}")
    meshcat = make_meshcat_from_args(args)
    if meshcat is not None:
        simulate(task, best.params, meshcat=meshcat, record=args.record)
        if args.record:
            _say(f"replay of the best run: {args.record}")
        wait_for_viewer(args)
    return 0 if best.met else 1
