"""Ray's overhead on one machine: the same clutter rounds through the local pool and as
Ray tasks (a local Ray instance), in one run; the tables must be equal.

    python benchmarks/bench_ray.py [--rounds 8] [--objects 3] [--workers 2]

Writes benchmarks/results/ray.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, describe  # noqa: E402
from binpick.experiments import dataset
from binpick.experiments.clutter import run_round
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.loader import load_scenario, replace_path, to_dict

RESULTS = Path(__file__).resolve().parent / "results"
TIMING = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--objects", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    import ray

    scenario = replace_path(load_scenario("clutter_bench"), "scene.objects.count", args.objects)
    settings = RunSettings(to_dict(scenario.validate()), args.rounds, "all")
    scratch = Path(tempfile.mkdtemp(prefix="binpick-ray-bench-"))
    t0 = time.perf_counter()
    run_rounds(settings, scratch / "local", run_round, workers=args.workers)
    local = time.perf_counter() - t0
    t0 = time.perf_counter()
    os.environ.setdefault("RAY_worker_niceness", "0")  # as experiments.ray_executor does
    ray.init(num_cpus=args.workers, log_to_driver=False)
    init = time.perf_counter() - t0
    t1 = time.perf_counter()
    run_rounds(settings, scratch / "ray", run_round, workers=args.workers, executor="ray")
    rounds = time.perf_counter() - t1
    t2 = time.perf_counter()
    ray.shutdown()
    shutdown = time.perf_counter() - t2
    a = dataset.consolidate(scratch / "local").drop_columns(TIMING).to_pylist()
    b = dataset.consolidate(scratch / "ray").drop_columns(TIMING).to_pylist()
    result = {"benchmark": "ray overhead", "code": code_version(), "rounds": args.rounds,
              "objects": args.objects, "workers": args.workers, "local_wall_s": local,
              "ray_init_s": init, "ray_rounds_s": rounds, "ray_shutdown_s": shutdown,
              "ray_total_s": init + rounds + shutdown, "attempts": len(a),
              "same_table": json.dumps(a) == json.dumps(b)}
    result["overhead_per_round_s"] = (result["ray_total_s"] - local) / args.rounds
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "ray.json").write_text(json.dumps(result, indent=1))
    md = markdown(result)
    (RESULTS / "ray.md").write_text(md)
    print(md)
    return 0 if result["same_table"] else 1


def markdown(r: dict) -> str:
    return (f"Ray on one machine, {describe(r['code'])}: {r['rounds']} clutter rounds of "
            f"{r['objects']} objects ({r['attempts']} attempts), {r['workers']} at a time.\n\n"
            "| executor | wall s | of which |\n|---|---:|---|\n"
            f"| local pool | {r['local_wall_s']:.1f} | |\n"
            f"| Ray (local instance) | {r['ray_total_s']:.1f} | ray.init {r['ray_init_s']:.1f}"
            f", rounds {r['ray_rounds_s']:.1f}, shutdown {r['ray_shutdown_s']:.1f} |\n\n"
            f"Same attempts table: {'yes' if r['same_table'] else 'NO'}; Ray's overhead "
            f"{r['overhead_per_round_s']:+.2f} s per round.\n")


if __name__ == "__main__":
    sys.exit(main())
