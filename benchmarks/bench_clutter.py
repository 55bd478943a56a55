"""Clutter-removal benchmark: grasp success and declutter rates per sampler.

Runs the `clutter_bench` protocol (piles dropped into bin 0, cleared with the
floating WSG 50) for each sampler on 5-object piles of the `all` set, and on
10-object piles. Attempt tables go to results/clutter/<code version>/<run>/;
the summary goes to benchmarks/results/clutter.{json,md}.

Every row records the code it ran on (the commit, see _provenance.py), its date
and its settings. A killed run resumes only in the folder of the same code
version and the same settings (the runner refuses anything else), so no row
mixes commits. A run replaces the saved rows of the same sampler and pile size
and keeps the others, each with its own commit and date.

    python benchmarks/bench_clutter.py [--rounds 40] [--rounds-10 20] [--workers 2] [--quick]
                                       [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version  # noqa: E402
from binpick.experiments import dataset, metrics
from binpick.experiments.clutter import run_round
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.loader import load_scenario, replace_path, to_dict

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
RUNS = ROOT / "results" / "clutter"
SAMPLERS = {"antipodal": ("antipodal",), "raycast": ("raycast",),
            "curvature": ("curvature",), "all three": ("antipodal", "raycast", "curvature"),
            "all three + contact check": ("antipodal", "raycast", "curvature")}
# Runs whose label asks for it turn on grasp.contact_check (see GraspConfig).
CONTACT_CHECK_SUFFIX = "+ contact check"


def run_one(label: str, samplers: tuple[str, ...], objects: int, rounds: int,
            workers: int, code: dict) -> dict:
    scenario = replace_path(load_scenario("clutter_bench"), "scene.objects.count", objects)
    scenario = replace_path(scenario, "grasp.samplers", samplers)
    checked = label.endswith(CONTACT_CHECK_SUFFIX)
    scenario = replace_path(scenario, "grasp.contact_check", checked).validate()
    # One folder per code version: a resume continues only a run of the same code.
    folder = RUNS / code["version"] / (f"{'+'.join(samplers)}{'_checked' if checked else ''}_"
                                       f"{objects}obj_{rounds}r_seed{scenario.seed}")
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
                             "contact_check": checked, "seed": scenario.seed,
                             "set": scenario.scene.objects.set},
                   schema_version=dataset.SCHEMA_VERSION)
    print(metrics.markdown(f"{label}, {objects} objects", summary), flush=True)
    return summary


def _merge_with_saved(results: list[dict], out: Path) -> list[dict]:
    """This run's rows replace saved rows of the same sampler and pile size; others stay,
    each with its own commit and date (a row never mixes runs)."""
    saved_file = out / "clutter.json"
    saved = json.loads(saved_file.read_text())["runs"] if saved_file.exists() else []
    key = lambda r: (r["objects_per_pile"], list(SAMPLERS).index(r["label"]))  # noqa: E731
    fresh = {key(r) for r in results}
    return sorted([r for r in saved if key(r) not in fresh] + results, key=key)


def markdown(results: list[dict], meta: dict) -> str:
    header, rule = metrics.MARKDOWN_HEADER.split("\n")
    lines = [f"Clutter removal, `clutter_bench` ({meta['set']} set, bin 0, floating WSG 50), "
             f"seed {meta['seed']}. GSR = successful grasps / attempts; DR = objects removed "
             "/ objects in the piles; Wilson 95% intervals. Each row is one run, of the "
             "commit and on the date it names.", "",
             header + " commit | date |", rule + "---|---|"]
    for r in results:
        code = r["code"]["version"]
        lines.append(metrics.markdown_row(f"{r['label']}, {r['objects_per_pile']} objects", r)
                     + f" {code[:7] + code[12:]} | {r['date']} |")
    inferred = sorted({r["code"]["version"][:7] for r in results if "how_known" in r["code"]})
    if inferred:
        lines += ["", f"Rows of commit {', '.join(inferred)} ran before the benchmark recorded "
                  "its commit: theirs is read from git history (the commit before the one that "
                  "published them; clutter.json says how)."]
    return "\n".join(lines) + "\n"


def plot(results: list[dict], path: Path) -> None:
    """Bar chart of GSR and DR per run, with their Wilson 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = [f"{r['label']}\n{r['objects_per_pile']} objects" for r in results]
    x = np.arange(len(results))
    fig, ax = plt.subplots(figsize=(8, 3.6))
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
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Clutter removal with the floating WSG 50 (clutter_bench)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=40, help="rounds of 5-object piles")
    p.add_argument("--rounds-10", type=int, default=20, help="rounds of 10-object piles")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--samplers", nargs="+", default=list(SAMPLERS), choices=list(SAMPLERS))
    p.add_argument("--samplers-10", nargs="+", default=["all three"], choices=list(SAMPLERS),
                   help="samplers run on 10-object piles")
    p.add_argument("--quick", action="store_true", help="4 and 2 rounds")
    p.add_argument("--plot-only", action="store_true",
                   help="redraw clutter.png from the saved clutter.json")
    p.add_argument("--out", type=Path, default=RESULTS,
                   help="folder of clutter.json, clutter.md and clutter.png")
    args = p.parse_args()
    out = args.out
    if args.plot_only:
        plot(json.loads((out / "clutter.json").read_text())["runs"], out / "clutter.png")
        return
    if args.quick:
        args.rounds, args.rounds_10 = 4, 2
    code = code_version()  # once: every row of this run names the same code
    results = [run_one(name, SAMPLERS[name], 5, args.rounds, args.workers, code)
               for name in args.samplers]
    if args.rounds_10:
        results += [run_one(name, SAMPLERS[name], 10, args.rounds_10, args.workers, code)
                    for name in args.samplers_10]
    base = load_scenario("clutter_bench")
    meta = {"set": base.scene.objects.set, "seed": base.seed}
    results = _merge_with_saved(results, out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "clutter.json").write_text(json.dumps({"meta": meta, "runs": results}, indent=1))
    (out / "clutter.md").write_text(markdown(results, meta))
    plot(results, out / "clutter.png")
    print(markdown(results, meta))


if __name__ == "__main__":
    main()
