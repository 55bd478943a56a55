"""Clutter-removal benchmark: grasp success and declutter rates per sampler.

Runs the `clutter_bench` protocol (piles dropped into bin 0, cleared with the
floating WSG 50, pushing when stuck) on 5-object piles of the `all` set, with and
without the contact check and double-pick guard, and on 10-object piles of each
set, at friction 0.5, with depth noise on, and with a cheaper (320x240 cameras) and a
costlier (ball normals) perception (``RUNS``). Attempt tables go to
results/clutter/<code version>/<run>/; the summary goes to
benchmarks/results/clutter.{json,md}.

Every row records the code it ran on (the commit, see _provenance.py), its date
and its settings. A killed run resumes only in the folder of the same code
version and the same settings (the runner refuses anything else), so no row
mixes commits. A run replaces the saved row of the same label and keeps the others, each
with its own commit and date.

    python benchmarks/bench_clutter.py [--rounds 20] [--rounds-5 40] [--runs LABEL ...]
                                       [--workers 2] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, short_version  # noqa: E402
from binpick.experiments import dataset, metrics
from binpick.experiments.clutter import run_round, stop_rule
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.loader import load_scenario, replace_path, to_dict
from binpick.spec.grasp import PRIMARY_SAMPLERS

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
RUNS_DIR = ROOT / "results" / "clutter"
ALL = PRIMARY_SAMPLERS  # and grasp.fallback_samplers, the scenario's
# The grasp post-checks off (scoring._post_check): the planner as it was before them.
NO_CHECKS = {"grasp.face_check": False, "grasp.contact_check": False,
             "grasp.double_pick_guard": False, "grasp.torque_check": False,
             "grasp.max_hand_tilt": math.pi, "grasp.pad_clearance": 0.0}
LOW_RES = {"perception.rig.cameras[*].width": 320, "perception.rig.cameras[*].height": 240,
           "perception.normals.window": 2}
BALL = {"perception.normals.neighbourhood": "ball"}
# Each run: label -> (objects per pile, object set, samplers, scenario overrides).
# Every run uses the scenario's defaults otherwise (post-checks on, pushes when stuck).
RUNS = {
    "all three, all set": (5, "all", ALL, {}),
    "no checks, all set": (5, "all", ALL, NO_CHECKS),
    "all three, ycb set": (10, "ycb", ALL, {}),
    "all three, primitives set": (10, "primitives", ALL, {}),
    "all three, all set (10)": (10, "all", ALL, {}),
    "friction 0.5, all set": (10, "all", ALL, {"physics.static_friction": 0.5,
                                               "physics.dynamic_friction": 0.4}),
    "depth noise on, all set": (10, "all", ALL, {"perception.noise.enabled": True}),
    # Cameras at half the resolution (the window normals' window halved to match): the
    # planning-time target (100 ms) against what grasping loses.
    "320x240 cameras, all set": (10, "all", ALL, LOW_RES),
    "320x240 cameras, ycb set": (10, "ycb", ALL, LOW_RES),
    # Every second pixel of every second row (normals still from full-resolution
    # neighbours): the planning-time target against what grasping loses.
    "pixel stride 2, all set": (10, "all", ALL, {"perception.pixel_stride": 2}),
    # The more accurate, slower normals (perception.normals.neighbourhood: ball).
    "ball normals, all set": (10, "all", ALL, BALL),
    "ball normals, ycb set": (10, "ycb", ALL, BALL),
    # Other piles of the same protocol (the scenario's seed draws every round's pile):
    # nothing was tuned on them.
    "all three, ycb set, seed 1": (10, "ycb", ALL, {"seed": 1}),
    "all three, all set (10), seed 1": (10, "all", ALL, {"seed": 1}),
    # The procedural families (scene.families' default ranges), and larger, thicker ones:
    # neither range was used while tuning the planner.
    "all three, families set": (10, "families", ALL, {}),
    "all three, families, large": (10, "families", ALL, {
        "scene.families.arm": (0.10, 0.14), "scene.families.width": (0.045, 0.06),
        "scene.families.height": (0.04, 0.06), "scene.families.ring_radius": (0.06, 0.08),
        "scene.families.extent": (0.07, 0.095)}),
}
QUICK = ("all three, all set", "all three, ycb set")


def run_scenario(label: str):
    """The validated ``clutter_bench`` scenario of run ``label``."""
    objects, object_set, samplers, overrides = RUNS[label]
    scenario = replace_path(load_scenario("clutter_bench"), "scene.objects.count", objects)
    scenario = replace_path(scenario, "scene.objects.set", object_set)
    scenario = replace_path(scenario, "grasp.samplers", samplers)
    for path, value in overrides.items():
        scenario = replace_path(scenario, path, value)
    return scenario.validate()


def run_one(label: str, rounds: int, workers: int, code: dict) -> dict:
    objects, object_set, samplers, overrides = RUNS[label]
    scenario = run_scenario(label)
    # One folder per code version: a resume continues only a run of the same code.
    slug = "".join(c if c.isalnum() else "_" for c in label)
    folder = RUNS_DIR / code["version"] / f"{slug}_{objects}obj_{rounds}r_seed{scenario.seed}"
    settings = RunSettings(to_dict(scenario), rounds, ",".join(samplers),
                           code_version=code["version"])
    t0 = time.perf_counter()
    summaries = run_rounds(settings, folder, run_round, workers=workers,
                           resume=(folder / "run.json").exists(),
                           progress=lambda d, n, s: print(f"  {label}, {objects} objects: "
                                                          f"round {d}/{n}", flush=True))
    table = dataset.consolidate(folder)
    summary = metrics.summarize(table, summaries)
    summary.update(label=label, samplers=list(samplers), objects_per_pile=objects,
                   wall_s=time.perf_counter() - t0, folder=str(folder.relative_to(ROOT)),
                   code=code, date=time.strftime("%Y-%m-%d"),
                   settings={"rounds": rounds, "objects": objects, "samplers": list(samplers),
                             "set": object_set, "overrides": overrides, "seed": scenario.seed,
                             "stop_rule": stop_rule(scenario.benchmark)},
                   schema_version=dataset.SCHEMA_VERSION)
    print(metrics.markdown(f"{label}, {objects} objects", summary), flush=True)
    return summary


def _merge_with_saved(results: list[dict], out: Path) -> list[dict]:
    """This run's rows replace saved rows of the same sampler and pile size; others stay,
    each with its own commit and date (a row never mixes runs)."""
    saved_file = out / "clutter.json"
    saved = json.loads(saved_file.read_text())["runs"] if saved_file.exists() else []
    saved = [r for r in saved if r["label"] in RUNS]  # rows of retired runs are dropped
    order = list(RUNS)
    fresh = {r["label"] for r in results}
    return sorted([r for r in saved if r["label"] not in fresh] + results,
                  key=lambda r: order.index(r["label"]))


def markdown(results: list[dict], meta: dict) -> str:
    header, rule = metrics.MARKDOWN_HEADER.split("\n")
    lines = [f"Clutter removal, `clutter_bench` (bin 0, floating WSG 50, all three samplers), "
             f"seed {meta['seed']}. GSR = successful grasps / attempts; DR = objects removed "
             "/ objects in the piles; Wilson 95% intervals; pushes are not grasp attempts. "
             "Each row is one run, of the commit and on the date it names.", "",
             header + " commit | date |", rule + "---|---|"]
    for r in results:
        lines.append(metrics.markdown_row(f"{r['label']}, {r['objects_per_pile']} objects", r)
                     + f" {short_version(r['code'])} | {r['date']} |")
    lines += failure_tables(results)
    lines += left_in_bins(results)
    inferred = sorted({r["code"]["version"][:7] for r in results if "how_known" in r["code"]})
    if inferred:
        lines += ["", f"Rows of commit {', '.join(inferred)} ran before the benchmark recorded "
                  "its commit: theirs is read from git history (the commit before the one that "
                  "published them; clutter.json says how)."]
    return "\n".join(lines) + "\n"


# The runs whose attempts the failure analysis pools: default settings, 10-object piles.
ANALYSED = ("all three, ycb set", "all three, primitives set", "all three, all set (10)")
# The runs of the procedural families, each analysed by family on its own.
FAMILY_RUNS = ("all three, families set", "all three, families, large")
FAILURES = ("slip", "miss", "double_pick", "collision_abort", "blew_up", "planner_error")


def _pooled(results: list[dict], key: str, labels=ANALYSED) -> dict[str, dict[str, int]]:
    pooled: dict[str, dict[str, int]] = {}
    for r in results:
        if r["label"] in labels:
            for name, counts in r.get(key, {}).items():
                row = pooled.setdefault(name, {})
                for outcome, n in counts.items():
                    row[outcome] = row.get(outcome, 0) + n
    return pooled


def left_in_bins(results: list[dict]) -> list[str]:
    """Markdown: per run that recorded it, what its rounds left in the bin and how much of
    that lay too wide for the open hand across every horizontal direction."""
    lines = []
    for r in results:
        if "rounds_left_too_wide" not in r:
            continue
        left = ", ".join(f"{k} {v}" for k, v in r["left"].items()) or "nothing"
        wide = ", ".join(f"{k} {v}" for k, v in r["left_too_wide"].items()) or "none"
        lines.append(f"- {r['label']}, {r['objects_per_pile']} objects: left in the bin "
                     f"{left}; lying too wide to grasp as they lay: {wide} (in "
                     f"{r['rounds_left_too_wide']} of {r['rounds']} rounds).")
    if lines:
        lines = ["", "What the rounds left in the bin, and of it what lay wider than the open "
                 "hand across every horizontal direction (no top-down grasp holds it as it "
                 "lies; the judge's ground truth, not the planner's):", ""] + lines
    return lines


def failure_tables(results: list[dict]) -> list[str]:
    """Markdown: outcomes per aimed object and per pile size, pooled over ANALYSED."""
    by_object = _pooled(results, "outcomes_by_target")
    if not by_object:
        return []
    head = "| {} | attempts | success | " + " | ".join(FAILURES) + " |"
    rule = "|---|---:|---:|" + "---:|" * len(FAILURES)

    def row(name, c):
        n = sum(c.values())
        return (f"| {name} | {n} | {100 * c.get('success', 0) / max(n, 1):.0f}% | "
                + " | ".join(str(c.get(f, 0)) for f in FAILURES) + " |")

    lines = ["", f"Outcomes by the object each grasp aimed at (the one owning most cloud "
             f"points between the pads), pooled over the runs {', '.join(ANALYSED)}:", "",
             head.format("object"), rule]
    lines += [row(name, c) for name, c in sorted(by_object.items(),
                                                 key=lambda kv: -sum(kv[1].values()))]
    by_size = _pooled(results, "outcomes_by_objects_before")
    buckets: dict[str, dict[str, int]] = {}
    for size, counts in by_size.items():
        k = int(size)
        label = "1-3" if k <= 3 else "4-6" if k <= 6 else "7-10"
        for outcome, n in counts.items():
            buckets.setdefault(label, {})[outcome] = buckets.get(label, {}).get(outcome, 0) + n
    lines += ["", "The same attempts by the objects still in the bin:", "",
              head.format("objects in the bin"), rule]
    lines += [row(name, buckets[name]) for name in ("7-10", "4-6", "1-3") if name in buckets]
    tiered = tuple(r["label"] for r in results
                   if r["label"] in ANALYSED and r.get("outcomes_by_tier"))
    if tiered:  # rows run before the tiers were recorded have none
        by_tier = _pooled(results, "outcomes_by_tier", tiered)
        lines += ["", "Attempts by the post-check tier of their grasp and the check that "
                  "demoted it (0: passed every check; 1: demoted for the hand's pose alone; "
                  f"2: by a check of the cloud), pooled over the runs {', '.join(tiered)}:",
                  "", head.format("tier"), rule]
        lines += [row(name, by_tier[name]) for name in sorted(by_tier)]
    for label in FAMILY_RUNS:
        by_family = _pooled(results, "outcomes_by_target", (label,))
        if by_family:
            lines += ["", f"Outcomes by the family each grasp aimed at, \"{label}\":", "",
                      head.format("family"), rule]
            lines += [row(name, c) for name, c in sorted(by_family.items(),
                                                         key=lambda kv: -sum(kv[1].values()))]
    return lines


def plot_failures(results: list[dict], path: Path) -> None:
    """Stacked bars: each aimed object's attempts by outcome, pooled over ANALYSED."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    by_object = _pooled(results, "outcomes_by_target")
    if not by_object:
        return
    names = sorted(by_object, key=lambda n: -sum(by_object[n].values()))
    fig, ax = plt.subplots(figsize=(8, 3.4))
    bottom = np.zeros(len(names))
    for outcome in ("success",) + FAILURES:
        v = np.array([by_object[n].get(outcome, 0) for n in names], float)
        if v.any():
            ax.bar(names, v, bottom=bottom, label=outcome)
            bottom += v
    ax.set_ylabel("grasp attempts")
    ax.tick_params(axis="x", labelsize=7, rotation=30)
    ax.legend(fontsize=7)
    ax.set_title("Outcomes by aimed object, 10-object piles (clutter_bench)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot(results: list[dict], path: Path) -> None:
    """Bar chart of GSR and DR per run, with their Wilson 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    # One line per part of the label, and room for each: the runs keep growing.
    labels = ["\n".join(textwrap.fill(part, 13) for part in r["label"].split(", "))
              + f"\n{r['objects_per_pile']} objects" for r in results]
    x = np.arange(len(results))
    fig, ax = plt.subplots(figsize=(max(8.0, 1.1 * len(results)), 4.0))
    for k, (metric, name) in enumerate((("gsr", "grasp success"), ("dr", "declutter"))):
        rate = np.array([r[metric]["successes"] / r[metric]["trials"] for r in results])
        lo = rate - np.array([r[metric]["low"] for r in results])
        hi = np.array([r[metric]["high"] for r in results]) - rate
        ax.bar(x + (k - 0.5) * 0.38, 100 * rate, 0.38, yerr=100 * np.vstack([lo, hi]),
               capsize=3, label=name)
    ax.axhline(95, color="grey", lw=0.8, ls="--")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("% (Wilson 95% CI)")
    ax.set_ylim(50, 100)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)  # clear of the bars
    ax.set_title("Clutter removal with the floating WSG 50 (clutter_bench)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=20, help="rounds of each run")
    p.add_argument("--rounds-5", type=int, default=40, help="rounds of the 5-object runs")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--runs", nargs="+", default=list(RUNS), choices=list(RUNS))
    p.add_argument("--quick", action="store_true", help="4 rounds of two runs")
    p.add_argument("--report-only", action="store_true",
                   help="rewrite clutter.md and clutter.png from the saved clutter.json")
    p.add_argument("--out", type=Path, default=RESULTS,
                   help="folder of clutter.json, clutter.md and clutter.png")
    p.add_argument("--list", action="store_true",
                   help="print each run's settings (its scenario validated) and exit")
    args = p.parse_args()
    out = args.out
    if args.list:
        for label in args.runs:
            objects, object_set, _, overrides = RUNS[label]
            run_scenario(label)  # a typo in an override fails here, not an hour in
            print(f"{label}: {objects} objects of {object_set}, {overrides or 'defaults'}")
        return
    if args.report_only:
        saved = json.loads((out / "clutter.json").read_text())
        (out / "clutter.md").write_text(markdown(saved["runs"], saved["meta"]))
        plot(saved["runs"], out / "clutter.png")
        plot_failures(saved["runs"], out / "clutter_failures.png")
        return
    if args.quick:
        args.rounds = args.rounds_5 = 4
        args.runs = list(QUICK)
    code = code_version()  # once: every row of this run names the same code
    results = []
    for label in args.runs:
        rounds = args.rounds_5 if RUNS[label][0] == 5 else args.rounds
        results.append(run_one(label, rounds, args.workers, code))
        # Written after every run: a long benchmark keeps what it measured so far.
        base = load_scenario("clutter_bench")
        meta = {"seed": base.seed}
        merged = _merge_with_saved(results, out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "clutter.json").write_text(json.dumps({"meta": meta, "runs": merged}, indent=1))
        (out / "clutter.md").write_text(markdown(merged, meta))
    plot(merged, out / "clutter.png")
    plot_failures(merged, out / "clutter_failures.png")
    print(markdown(merged, meta))


if __name__ == "__main__":
    main()
