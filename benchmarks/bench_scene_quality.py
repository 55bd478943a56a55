"""Scenes a user can trust: how often a pile ends with every object inside the bin, at
rest and within the penetration tolerance, per object set and pile size.

For each (set, object count) it generates scenes of the `clutter_3d` scenario
from ``--seeds`` seeds (hydroelastic contact, the scenario's own physics) and
counts the scenes that pass each check, with Wilson 95% intervals, how many
needed re-drops (``scene.settle.redrops``), and the settle wall time. It also
finds the largest pile each set fits (the capacity check, over the same
seeds' draws). Writes benchmarks/results/scene_quality.{json,md}; with
``--presettle`` (scene.settle.presettle) scene_quality_presettled.{json,md}, with
``--sleep`` (scene.settle.sleep) scene_quality_sleeping.{json,md}.

Each scene's result is appended to results/scene_quality/<code version>/<name>.jsonl
as it finishes, so a killed run started again at the same code skips the scenes
it has (another code version starts a file of its own). A run replaces the saved
rows of the sets and counts it ran and keeps the others, each row naming its commit.

    python benchmarks/bench_scene_quality.py [--sets all ycb primitives]
        [--counts 10 20 30] [--seeds 50] [--workers 2] [--presettle | --sleep]
        [--out benchmarks/results] [--runs-dir results/scene_quality]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, describe, short_version  # noqa: E402
from binpick.errors import ScenarioError
from binpick.experiments.pool import imap_unordered
from binpick.experiments.stats import wilson
from binpick.loader import load_scenario, replace_path, to_dict
from binpick.models.bins import capacity_check, station_bins
from binpick.runtime import keep_freed_memory
from binpick.scene.drop import draw_scene_objects, generate

RESULTS = Path(__file__).resolve().parent / "results"
RUNS_DIR = Path(__file__).resolve().parents[1] / "results" / "scene_quality"


def scenario_for(object_set: str, count: int, seed: int, presettle: bool = False,
                 sleep: bool = False):
    base = replace_path(load_scenario("clutter_3d"), "scene.objects.count", count)
    base = replace_path(base, "scene.objects.set", object_set)
    base = replace_path(base, "scene.settle.presettle", presettle)
    base = replace_path(base, "scene.settle.sleep", sleep)
    return dataclasses.replace(base, seed=seed).validate()


def one_scene(object_set: str, count: int, seed: int, presettle: bool = False,
              sleep: bool = False) -> dict:
    """One scene's checks (a worker job); a draw over the bin's capacity is refused before
    any simulation and counted as such."""
    keep_freed_memory()  # as `binpick scene` does; this may be a fresh worker process
    try:
        state = generate(scenario_for(object_set, count, seed, presettle, sleep))
    except ScenarioError as e:
        return {"seed": seed, "status": "over_capacity", "inside": False, "at_rest": False,
                "penetration_ok": False, "passed": False, "max_penetration_mm": 0.0,
                "redropped": 0, "redrop_rounds": 0, "wall_s": 0.0, "sim_time_s": 0.0,
                "reason": str(e)}
    q, t = state.quality, state.timings
    return {"seed": seed, "status": str(q.status), "inside": q.inside_bin and not q.lost,
            "at_rest": q.at_rest, "penetration_ok": q.max_penetration <= q.max_penetration_allowed,
            "passed": q.passed, "max_penetration_mm": 1e3 * q.max_penetration,
            "redropped": len(q.redropped), "redrop_rounds": q.redrop_rounds,
            "wall_s": t.total_wall, "sim_time_s": t.sim_time}


def largest_pile(object_set: str, seeds: int, limit: int = 200) -> int:
    """The largest count whose draws pass the capacity check for every seed."""
    best = 0
    for count in range(1, limit + 1):
        try:
            for seed in range(seeds):
                scenario = scenario_for(object_set, count, seed)
                objects = draw_scene_objects(scenario)
                target = station_bins(scenario.scene.bin)[scenario.scene.bin_index]
                capacity_check(target, sum(o.volume for o in objects), count)
        except ScenarioError:
            return best
        best = count
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", nargs="+", default=["all", "ycb", "primitives"])
    ap.add_argument("--counts", type=int, nargs="+", default=[10, 20, 30])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=RESULTS,
                    help="folder of the summary JSON and markdown")
    ap.add_argument("--runs-dir", type=Path, default=RUNS_DIR,
                    help="folder of the per-scene records a killed run resumes from")
    ap.add_argument("--presettle", action="store_true",
                    help="presettle every pile under point contact (scene.settle.presettle)")
    ap.add_argument("--sleep", action="store_true",
                    help="resting objects asleep until all rest (scene.settle.sleep)")
    args = ap.parse_args()
    if args.presettle and args.sleep:
        ap.error("--presettle and --sleep are measured one at a time")
    code = code_version()
    name = ("scene_quality_presettled" if args.presettle else
            "scene_quality_sleeping" if args.sleep else "scene_quality")
    log_path = args.runs_dir / code["version"] / f"{name}.jsonl"
    runs = _done(log_path)
    resumed = len(runs)
    jobs = {(s, n, seed): (s, n, seed, args.presettle, args.sleep) for s in args.sets
            for n in args.counts for seed in range(args.seeds) if (s, n, seed) not in runs}
    if runs:
        print(f"resuming {log_path}: {len(runs)} scenes done, {len(jobs)} to go", flush=True)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with log_path.open("a") as out:
        for i, (key, result) in enumerate(imap_unordered(one_scene, jobs, args.workers), 1):
            runs[key] = result
            out.write(json.dumps({"key": list(key), "result": result}) + "\n")
            out.flush()
            print(f"[{i}/{len(jobs)}] {key[0]:10s} n={key[1]:2d} seed={key[2]:2d}: "
                  f"{result['status']:12s} {result['wall_s']:6.2f} s, re-dropped "
                  f"{result['redropped']}", flush=True)
    rows = []
    for s in args.sets:
        for n in args.counts:
            drawn = [runs[(s, n, seed)] for seed in range(args.seeds)]
            # A draw over capacity is refused before any simulation: it is no scene, so
            # the rates count the dropped scenes and the refusals are a column of their own.
            r = [x for x in drawn if x["status"] != "over_capacity"]
            if not r:
                rows.append({"set": s, "objects": n, "trials": 0,
                             "refused": len(drawn), "commit": short_version(code)})
                continue
            rate = {k: dataclasses.asdict(wilson(sum(x[k] for x in r), len(r)))
                    for k in ("inside", "at_rest", "penetration_ok", "passed")}
            rows.append({"set": s, "objects": n, "trials": len(r),
                         "refused": len(drawn) - len(r), "commit": short_version(code), **rate,
                         "needed_redrop": sum(x["redropped"] > 0 for x in r),
                         "redropped_objects": sum(x["redropped"] for x in r),
                         "max_redrop_rounds": max(x["redrop_rounds"] for x in r),
                         "median_wall_s": statistics.median(x["wall_s"] for x in r),
                         "max_penetration_mm": max(x["max_penetration_mm"] for x in r),
                         "failures": {x["seed"]: x["status"] for x in r if not x["passed"]}})
    largest = {s: largest_pile(s, args.seeds) for s in args.sets}
    rows, largest = _keep_saved(args.out / f"{name}.json", args.seeds, rows, largest)
    result = {"benchmark": "scene quality", "code": code, "date": time.strftime("%Y-%m-%d"),
              "seeds": args.seeds, "wall_total_s": time.perf_counter() - t0,
              "resumed_scenes": resumed,
              "presettle": args.presettle, "sleep": args.sleep,
              "scenario": to_dict(scenario_for("all", 10, 0))["physics"],
              "largest_pile": largest,
              "rows": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{name}.json").write_text(json.dumps(result, indent=1))
    md = markdown(result)
    (args.out / f"{name}.md").write_text(md)
    print(md)
    return 0


def _keep_saved(path: Path, seeds: int, rows: list, largest: dict) -> tuple[list, dict]:
    """``rows`` with the saved rows of other (set, count) pairs kept (each with its
    commit; rows saved before rows named theirs carry the file's), when the saved file
    ran as many seeds; ordered by set, then count."""
    if not path.exists():
        return rows, largest
    saved = json.loads(path.read_text())
    if saved.get("seeds") != seeds:
        return rows, largest
    ran = {(r["set"], r["objects"]) for r in rows}
    old = [{**r, "commit": r.get("commit", short_version(saved["code"]))}
           for r in saved["rows"] if (r["set"], r["objects"]) not in ran]
    order = {s: i for i, s in enumerate(["all", "ycb", "primitives"])}
    merged = sorted(old + rows, key=lambda r: (order.get(r["set"], len(order)), r["set"],
                                               r["objects"]))
    return merged, {**saved.get("largest_pile", {}), **largest}


def _done(path: Path) -> dict:
    """The scenes already in ``path`` (a run's JSON lines), by (set, count, seed); a line
    cut short by a kill is dropped, and its scene runs again."""
    done: dict = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            s, n, seed = row["key"]
            done[(s, int(n), int(seed))] = row["result"]
    return done


def _rate(d: dict) -> str:
    return f"{d['successes']}/{d['trials']} [{100 * d['low']:.0f}, {100 * d['high']:.0f}]%"


def markdown(result: dict) -> str:
    lines = [f"Scene quality of `clutter_3d` piles over {result['seeds']} seeds per row "
             + ("(presettled under point contact, then settled and judged at the scenario's "
                "hydroelastic physics), " if result.get("presettle") else
                "(resting objects asleep until all rest, then all awake, settled and judged "
                "at the scenario's hydroelastic physics), " if result.get("sleep") else
                "(hydroelastic, the scenario's physics), ")
             + f"this run {describe(result['code'])} (each row's commit in its last "
             "column); Wilson 95% intervals. A scene passes when every object is inside "
             "the bin, all are at rest, "
             "and the deepest penetration is within 2 mm. A draw over the bin's capacity is "
             "refused before it is dropped, with an error naming the count: such a draw is "
             "no scene, so it is counted as refused, not in the rates.", "",
             "| set | objects | scenes (refused) | all inside | at rest | penetration <= 2 mm | "
             "passed | needed a re-drop (objects) | median wall s | max pen. mm | "
             "failed seeds | commit |",
             "|---|---:|---:|---|---|---|---|---:|---:|---:|---|---|"]
    refused_all = []
    for r in result["rows"]:
        if not r["trials"]:
            refused_all.append(f"{r['objects']} objects of `{r['set']}`")
            continue
        failed = ", ".join(f"{k} ({v})" for k, v in list(r["failures"].items())[:6])
        more = len(r["failures"]) - 6
        lines.append(f"| {r['set']} | {r['objects']} | {r['trials']} ({r['refused']}) | "
                     f"{_rate(r['inside'])} | "
                     f"{_rate(r['at_rest'])} | {_rate(r['penetration_ok'])} | "
                     f"{_rate(r['passed'])} | {r['needed_redrop']} ({r['redropped_objects']}) | "
                     f"{r['median_wall_s']:.2f} | {r['max_penetration_mm']:.2f} | "
                     f"{failed or '-'}{f' and {more} more' if more > 0 else ''} | "
                     f"{r.get('commit', short_version(result['code']))} |")
    if refused_all:
        lines += ["", "Refused for every seed (over the bin's capacity): "
                  + ", ".join(refused_all) + "."]
    lines += ["", "Largest pile each set fits (the capacity check passes for every seed's "
              "draw): " + ", ".join(f"{s} {n}" for s, n in result["largest_pile"].items()) + "."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
