"""Learned against geometric grasp ranking on held-out piles, in the same run.

The test piles are the clutter benchmark's: 10-object piles of the `all` set and
of the `ycb` set, `clutter_bench` at seed 0 (every round its own pile seed). Each
pile is cleared twice, once ranked by the geometric cost and once by the learned
model (``grasp.ranker: learned``), with everything else the same. The model's
card lists the pile seeds it was trained and validated on; the benchmark refuses
to run when a test pile is among them.

The learning curve (``--curve-data``) trains models on growing subsets of the
labelled piles and scores each on the same validation piles (ROC-AUC, and how
often the model's top-1 of a pile state succeeded against the geometric cost's),
offline from the labels; ``--curve-test`` scores the same models on labelled test
piles too (``binpick data --seed 0`` labels the benchmark's own piles).

Attempt tables go to results/learned/<code version>/<run>/; the summary goes to
benchmarks/results/learned.{json,md}. Rows name their commit.

    python benchmarks/bench_learned.py [--model PATH] [--rounds 20] [--workers 2]
                                       [--sets all ycb] [--curve-data DIR ...]
                                       [--curve-test DIR ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, short_version  # noqa: E402
from binpick.experiments import dataset, metrics
from binpick.experiments.clutter import round_scenario, round_seed, run_round
from binpick.experiments.runner import RunSettings, run_rounds
from binpick.grasping.learned import MODEL_FILE, load_model, shipped_model
from binpick.loader import load_scenario, replace_path, to_dict

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
RUNS_DIR = ROOT / "results" / "learned"
OBJECTS = 10
CURVE_SIZES = (500, 1000, 2000, 3000, 4000, 6000, 8000, 10000)


def test_scenario(object_set: str, ranker: str, model: Path):
    scenario = load_scenario("clutter_bench")
    for path, value in (("scene.objects.count", OBJECTS), ("scene.objects.set", object_set),
                        ("grasp.ranker", ranker)):
        scenario = replace_path(scenario, path, value)
    if ranker == "learned":
        scenario = replace_path(scenario, "grasp.model", str(model))
    return scenario.validate()


def check_held_out(model_info: dict, seed: int, rounds: int) -> None:
    """SystemExit if a test pile's seed is one the model trained or validated on."""
    seen = set(model_info.get("piles", {}).get("train_seeds", [])) | set(
        model_info.get("piles", {}).get("validation_seeds", []))
    test = {round_seed(seed, r) for r in range(rounds)}
    if seen & test:
        raise SystemExit(f"the model saw {len(seen & test)} of the test piles (seeds "
                         f"{sorted(seen & test)[:5]}); train it on other piles")


def run_one(object_set: str, ranker: str, model: Path, rounds: int, workers: int,
            code: dict, tag: str = "") -> dict:
    scenario = test_scenario(object_set, ranker, model)
    kind = ranker
    if ranker == "learned" and scenario.grasp.min_p_success > 0:
        kind = f"learned (p >= {scenario.grasp.min_p_success:g})"
    if tag and ranker == "learned":  # another model than the table's: its own rows
        kind = f"{kind}, {tag}"
    label = f"{kind}, {object_set} set"
    slug = "".join(c if c.isalnum() else "_" for c in kind) + \
        f"_{object_set}_{OBJECTS}obj_{rounds}r_seed{scenario.seed}"
    folder = RUNS_DIR / code["version"] / slug
    settings = RunSettings(to_dict(scenario), rounds, ",".join(scenario.grasp.samplers),
                           code_version=code["version"])
    t0 = time.perf_counter()
    summaries = run_rounds(settings, folder, run_round, workers=workers,
                           resume=(folder / "run.json").exists(),
                           progress=lambda d, n, s: print(f"  {label}: round {d}/{n}",
                                                          flush=True))
    table = dataset.consolidate(folder)
    summary = metrics.summarize(table, summaries)
    p = [dict(t).get("p_success") for t in table.column("cost_terms").to_pylist()]
    summary.update(label=label, ranker=ranker, set=object_set, objects_per_pile=OBJECTS,
                   wall_s=time.perf_counter() - t0, folder=str(folder.relative_to(ROOT)),
                   code=code, date=time.strftime("%Y-%m-%d"), seed=scenario.seed,
                   rounds=rounds, mean_p_success=(sum(v for v in p if v is not None)
                                                  / max(sum(v is not None for v in p), 1)),
                   schema_version=dataset.SCHEMA_VERSION)
    print(metrics.markdown(label, summary), flush=True)
    return summary


def planning_times(model: Path, piles: int) -> dict:
    """Median and p95 ms of perception + planning and of the learned ranker's own step,
    geometric against learned on the same clouds (the first ``piles`` test piles, as
    dropped), in this process alone: the round tables' plan times share the machine with
    the other workers."""
    import dataclasses

    from binpick.experiments.clutter import camera_obstacles
    from binpick.grasping.scoring import plan_grasp
    from binpick.models.bins import station_bins
    from binpick.perception.pipeline import perceive
    from binpick.perception.render import build_rendered_scene
    from binpick.scene.drop import generate

    times: dict[str, list[float]] = {"perceive": [], "geometric": [], "learned": [], "rank": []}
    base = test_scenario("all", "learned", model)
    for r in range(piles):
        scenario = round_scenario(base, r)
        state = generate(scenario)
        rendered = build_rendered_scene(state, scenario=scenario)
        bins, obstacles = station_bins(scenario.scene.bin), camera_obstacles(scenario)
        for _ in range(3):  # three perceptions per pile, as a round repeats them
            # Posing the objects again, as a round does, makes the cameras render anew:
            # an unchanged context would hand back the last images from Drake's cache.
            rendered.show_only(range(len(state)), state.X_WO)
            t0 = time.perf_counter()
            cloud = perceive(state, scenario=scenario, rendered=rendered).cloud
            times["perceive"].append(time.perf_counter() - t0)
            for ranker in ("geometric", "learned"):
                config = dataclasses.replace(scenario.grasp, ranker=ranker)
                t0 = time.perf_counter()
                plan = plan_grasp(cloud, config, np.random.default_rng(r), bins=bins,
                                  obstacles=obstacles)
                times[ranker].append(time.perf_counter() - t0)
                if ranker == "learned":
                    times["rank"].append(plan.timings.get("rank", 0.0))

    def stats(v):
        return {"median_ms": 1e3 * float(np.median(v)), "p95_ms": 1e3 * float(np.quantile(v, 0.95)),
                "n": len(v)}

    return {k: stats(v) for k, v in times.items()}


def merge_with_saved(results: list[dict], saved_file: Path) -> list[dict]:
    """This run's rows replace saved rows of the same label; the others stay, each with
    its own commit and date (a row never mixes runs). Sorted by set, then label."""
    saved = json.loads(saved_file.read_text())["runs"] if saved_file.exists() else []
    fresh = {r["label"] for r in results}
    rows = [r for r in saved if r["label"] not in fresh] + results
    return sorted(rows, key=lambda r: (r["set"], r["ranker"] != "geometric", r["label"]))


def learning_curve(folders: list[Path], seed: int, out: Path,
                   test_folders: list[Path] = ()) -> list[dict]:
    """Models trained on growing subsets of ``folders``' training piles, each scored on
    the same validation piles and, offline, on the labelled test piles of
    ``test_folders`` (``binpick data`` on the benchmark's own pile seeds), one entry per
    folder. A test pile among the training or validation piles is refused."""
    from binpick.experiments.training import read_labelled, scores, split_by_pile, train_model

    data = read_labelled(folders)
    tests = {Path(f).name: read_labelled([f]) for f in test_folders}
    for name, test in tests.items():
        seen = np.intersect1d(np.unique(test.pile), np.unique(data.pile))
        if len(seen):
            raise SystemExit(f"{len(seen)} test pile(s) of {name} are labelled for training "
                             f"too (seeds {seen[:5].tolist()}); keep them apart")
    train, _ = split_by_pile(data, 0.2, seed)
    sizes = [n for n in CURVE_SIZES if n < len(train)] + [len(train)]
    rows = []
    for n in sizes:
        card = train_model(data, out / f"curve_{n}", seed=seed, limit=n)
        v = card.validation
        row = {"train_labels": card.labels["train"], "piles": card.piles["train"],
               "auc": v["auc"], "auc_geometric": v["auc_geometric"],
               "auc_within": v["auc_within"], "auc_within_geometric": v["auc_within_geometric"],
               "top1_model": v["top1"]["model"], "top1_geometric": v["top1"]["geometric"],
               "top1_oracle": v["top1"]["oracle"], "states": v["top1"]["states"],
               "validation_labels": card.labels["validation"], "test": {}}
        model = load_model(out / f"curve_{n}" / MODEL_FILE)
        for name, test in tests.items():
            s = scores(test, model.predict(test.X))
            t = s["top1"]
            row["test"][name] = {"labels": s["labels"], "auc": s["auc"],
                                 "auc_within": s["auc_within"],
                                 "auc_within_geometric": s["auc_within_geometric"],
                                 "top1_model": t["model_within_tiers"],
                                 "top1_geometric": t["geometric"], "top1_oracle": t["oracle"],
                                 "states": t["states"]}
        rows.append(row)
        print(f"  curve: {n} labels: AUC {v['auc']:.3f}", flush=True)
    return rows


def markdown(results: list[dict], curve: list[dict], meta: dict) -> str:
    header, rule = metrics.MARKDOWN_HEADER.split("\n")
    lines = [f"Learned against geometric ranking on held-out piles: `clutter_bench`, "
             f"{OBJECTS}-object piles, seed {meta['seed']} (pile seeds none of the model's "
             f"training or validation piles), floating WSG 50, all three samplers. Model: "
             f"{meta['model']} ({meta['model_labels']} labelled grasps from "
             f"{meta['model_piles']} piles). The learned ranker re-ranks the best "
             f"{meta['rank_pool']} distinct checked candidates within their tiers; "
             "\"p >= x\" rows drop those the model gives a success probability under x. "
             "Each row is one run, of the commit and on the date it names.", "",
             header + " commit | date |", rule + "---|---|"]
    for r in results:
        lines.append(metrics.markdown_row(r["label"], r) + f" {short_version(r['code'])} | "
                     f"{r['date']} |")
    if curve:
        lines += ["", "Learning curve, offline: models trained on the first N labelled grasps "
                  "(whole piles in a seeded order) and scored on the same validation piles. "
                  "Top-1: how often the best-scored candidate of a pile state succeeded in "
                  "physics.", "",
                  "| training labels | piles | ROC-AUC (geometric rank) | within pile states "
                  "(geometric) | top-1 model | top-1 geometric | top-1 best possible | pile "
                  "states |",
                  "|---:|---:|---|---|---:|---:|---:|---:|"]
        for c in curve:
            within = (f"{c['auc_within']:.3f} ({c['auc_within_geometric']:.3f})"
                      if "auc_within" in c else "-")
            lines.append(f"| {c['train_labels']} | {c['piles']} | {c['auc']:.3f} "
                         f"({c['auc_geometric']:.3f}) | {within} | {100 * c['top1_model']:.1f}% | "
                         f"{100 * c['top1_geometric']:.1f}% | {100 * c['top1_oracle']:.1f}% | "
                         f"{c['states']} |")
        names = sorted({name for c in curve for name in c.get("test", {})})
        if names:
            lines += ["", "The same models on labelled test piles, offline: "
                      + ", ".join(f"{name} ({curve[-1]['test'][name]['states']} pile states "
                                  f"of {curve[-1]['test'][name]['labels']} labels)"
                                  for name in names)
                      + ", the benchmark's own pile seeds, labelled by `binpick data`. "
                      "Top-1 within the check tiers, as the learned ranker orders (it also "
                      "drops p < 0.5, which this leaves out).", "",
                      "| training labels | " + " | ".join(
                          f"{name}: ROC-AUC | {name}: within states (geometric) | "
                          f"{name}: top-1 model / geometric / best" for name in names) + " |",
                      "|---:|" + "---|---|---|" * len(names)]
            for c in curve:
                cells = []
                for name in names:
                    t = c.get("test", {}).get(name)
                    cells += ([f"{t['auc']:.3f}", f"{t['auc_within']:.3f} "
                               f"({t['auc_within_geometric']:.3f})",
                               f"{100 * t['top1_model']:.1f}% / "
                               f"{100 * t['top1_geometric']:.1f}% / "
                               f"{100 * t['top1_oracle']:.1f}%"] if t else ["-"] * 3)
                lines.append(f"| {c['train_labels']} | " + " | ".join(cells) + " |")
    timing = meta.get("timing")
    if timing:
        lines += ["", f"Planning time on {timing['perceive']['n']} clouds of the test piles, "
                  f"measured alone (commit {meta['timing_code'][:7]}): perception "
                  f"{timing['perceive']['median_ms']:.0f} ms median; grasp planning "
                  f"{timing['geometric']['median_ms']:.0f} ms geometric, "
                  f"{timing['learned']['median_ms']:.0f} ms learned, of which the model's "
                  f"features and trees take {timing['rank']['median_ms']:.0f} ms "
                  f"(p95 {timing['rank']['p95_ms']:.0f} ms)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, default=shipped_model(),
                   help="the learned ranker's model (default: the shipped one)")
    p.add_argument("--rounds", type=int, default=20, help="test piles per set")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--sets", nargs="+", default=["all", "ycb"])
    p.add_argument("--rankers", nargs="+", default=["geometric", "learned"])
    p.add_argument("--curve-data", nargs="+", type=Path, default=[],
                   help="labelled folders (binpick data) for the learning curve")
    p.add_argument("--curve-test", nargs="+", type=Path, default=[],
                   help="labelled test piles (binpick data on the benchmark's pile seeds) "
                        "the learning curve's models are also scored on")
    p.add_argument("--timing-piles", type=int, default=0,
                   help="also time planning alone on this many test piles (no rounds run "
                        "with --rounds 0)")
    p.add_argument("--tag", default="",
                   help="names the learned rows of a --model other than the table's (e.g. "
                        "'model of 1000 labels'); they keep the table's meta")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args()
    model = load_model(args.model)
    base = load_scenario("clutter_bench")
    check_held_out(model.info, base.seed, args.rounds)
    code = code_version()
    meta = {"seed": base.seed, "model": str(model.path.relative_to(ROOT)
                                            if model.path.is_relative_to(ROOT) else model.path),
            "model_labels": model.info.get("labels", {}).get("train", "?"),
            "model_piles": model.info.get("piles", {}).get("train", "?"),
            "rank_pool": base.grasp.rank_pool}
    saved_file = args.out / "learned.json"
    saved = json.loads(saved_file.read_text()) if saved_file.exists() else {}
    saved_curve = saved.get("curve", [])
    kept = ("timing", "timing_code") + (("model", "model_labels", "model_piles")
                                        if args.tag else ())
    for key in kept:
        if key in saved.get("meta", {}):
            meta[key] = saved["meta"][key]
    if args.timing_piles:
        meta["timing"] = planning_times(model.path, args.timing_piles)
        meta["timing_code"] = code["version"]
    curve = learning_curve(args.curve_data, 0, RUNS_DIR / code["version"], args.curve_test) \
        if args.curve_data else saved_curve
    results, merged = [], merge_with_saved([], saved_file)
    if args.rounds == 0:  # timing only
        args.sets = []
        args.out.mkdir(parents=True, exist_ok=True)
        saved_file.write_text(json.dumps({"meta": meta, "runs": merged, "curve": curve},
                                         indent=1))
        (args.out / "learned.md").write_text(markdown(merged, curve, meta))
    for object_set in args.sets:
        for ranker in args.rankers:
            results.append(run_one(object_set, ranker, model.path, args.rounds, args.workers,
                                   code, args.tag))
            # Written after every run: a long benchmark keeps what it measured so far.
            merged = merge_with_saved(results, saved_file)
            args.out.mkdir(parents=True, exist_ok=True)
            saved_file.write_text(json.dumps({"meta": meta, "runs": merged, "curve": curve},
                                             indent=1))
            (args.out / "learned.md").write_text(markdown(merged, curve, meta))
    print(markdown(merged, curve, meta))


if __name__ == "__main__":
    main()
