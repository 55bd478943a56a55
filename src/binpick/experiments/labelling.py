"""Labelled grasps for learning: many candidates of one pile state, each tried in physics.

One round labels one pile (``binpick data``). At each stage the pile is
perceived once and planned once; the chosen candidates (``LabellingSpec``: the
best-ranked distinct ones, a spread over the remaining ranks, and random feasible
ones) are then each run from the same starting state, so every label describes
the same scene. The judge's verdict is the label. The best-ranked success takes
its object out and the next stage starts from what is left, so the labels cover
piles at every stage of clearing, as the benchmark meets them.

Rows are in the attempt schema (``dataset``). Their cost terms add the
candidate's ``rank`` among the plan's feasible candidates (0 is the geometric
cost's best), ``rank_fraction``, ``stage``, ``pick`` (``PICKS``) and every
feature of ``grasping.features`` as ``f.<name>``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from binpick.experiments import dataset
from binpick.experiments.clutter import (
    camera_obstacles,
    remove_lifted,
    round_scenario,
    settled_pile,
)
from binpick.experiments.grasp_trial import GraspOutcome, far_objects, run_grasp_trial
from binpick.experiments.judge import GraspStatus
from binpick.experiments.target import grasp_target
from binpick.grasping.cost import GraspScene
from binpick.grasping.features import FEATURE_VERSION, FEATURES, grasp_features
from binpick.grasping.grasp_cloud import cloud_in_gripper
from binpick.grasping.scoring import plan_grasp, top_k_unique
from binpick.loader import from_dict
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.perception.pipeline import perceive
from binpick.perception.render import build_rendered_scene
from binpick.runtime import keep_freed_memory
from binpick.scene.drop import generate
from binpick.scene.state import SceneState
from binpick.seeds import Stream
from binpick.spec import Scenario
from binpick.spec.learning import LabellingSpec

PICKS = ("top", "spread", "random")  # the ``pick`` term: 0, 1, 2
FEATURE_PREFIX = "f."
# m: objects whose bounding sphere stays this far from the gripper's axis on its way in
# are welded (the palm is 0.146 m wide: half of it, and 3 cm to spare).
FREEZE_REACH = 0.5 * WSG_50.body_size[0] + 0.03


def choose_candidates(order: np.ndarray, spec: LabellingSpec,
                      rng: np.random.Generator) -> list[tuple[int, int]]:
    """(rank, pick) pairs for one stage, ranks into ``order`` (the distinct feasible
    candidates, best first): the best ``spec.top``, ``spec.spread`` evenly spaced over
    the rest, then ``spec.random`` of what is left, at random."""
    n = len(order)
    top = list(range(min(spec.top, n)))
    rest = np.arange(len(top), n)
    spread = []
    if spec.spread and len(rest):
        at = np.unique(np.linspace(0, len(rest) - 1, min(spec.spread, len(rest))).round()
                       .astype(int))
        spread = [int(r) for r in rest[at]]
    left = np.setdiff1d(rest, spread)
    drawn = rng.choice(left, size=min(spec.random, len(left)), replace=False) if len(left) else []
    return ([(r, 0) for r in top] + [(r, 1) for r in spread]
            + [(int(r), 2) for r in sorted(drawn)])


def label_round(scenario_data: dict, round_index: int, out: Path) -> dict:
    """Label one pile and write its rows and marker into ``out``; returns its summary."""
    keep_freed_memory()  # this may be a fresh worker process
    scenario = round_scenario(from_dict(Scenario, scenario_data).validate(), round_index)
    seed = scenario.seed
    spec = scenario.labelling
    t0 = time.perf_counter()
    state = generate(scenario)
    summary = {"round": round_index, "scene_seed": seed, "scene_status": state.quality.status,
               "objects": len(state), "stages": 0, "labels": 0, "successes": 0,
               "stop": "", "feature_version": FEATURE_VERSION,
               "wall": {"scene": time.perf_counter() - t0, "perceive": 0.0, "plan": 0.0,
                        "trials": 0.0}}
    if state.quality.blew_up:
        summary["stop"] = "scene_blew_up"
        dataset.write_round_marker(out, round_index, summary)
        return summary
    if state.quality.lost:
        state = state.without(state.quality.lost)
    rng = scenario.rng(Stream.LABEL_PICK)
    bins, obstacles = station_bins(scenario.scene.bin), camera_obstacles(scenario)
    rendered = build_rendered_scene(state, scenario=scenario) if len(state) else None
    alive = list(range(len(state)))
    wall = summary["wall"]
    row_index = 0
    for stage in range(spec.stages):
        if len(state) == 0:
            summary["stop"] = "empty"
            break
        t = time.perf_counter()
        rendered.show_only(alive, state.X_WO)
        cloud = perceive(state, scenario=scenario, rendered=rendered).cloud
        wall["perceive"] += time.perf_counter() - t
        t = time.perf_counter()
        plan = plan_grasp(cloud, scenario.grasp, scenario.rng(Stream.CLUTTER_GRASP, stage),
                          bins=bins, obstacles=obstacles)
        ranked = plan.candidates
        order = top_k_unique(ranked, len(ranked), scenario.grasp.dedup_distance,
                             scenario.grasp.dedup_rot_scale)
        wall["plan"] += time.perf_counter() - t
        if not plan.ok or not len(order):
            summary["stop"] = f"no_grasp ({plan.status})"
            break
        chosen = choose_candidates(order, spec, rng)
        index = np.array([order[r] for r, _ in chosen], dtype=int)
        features = grasp_features(ranked.take(index), GraspScene.build(cloud, bins, obstacles),
                                  scenario.grasp)
        summary["stages"] += 1
        best_success = None
        for j, ((rank, pick), k) in enumerate(zip(chosen, index)):
            X_WG = ranked.X_WG[k]
            t = time.perf_counter()
            outcome, frozen = label_grasp(state, X_WG, scenario)
            wall["trials"] += time.perf_counter() - t
            terms = {**ranked.record(k), "rank": float(rank),
                     "rank_fraction": rank / max(len(order) - 1, 1), "stage": float(stage),
                     "pick": float(pick), "frozen": float(frozen),
                     **{FEATURE_PREFIX + name: float(v) for name, v in zip(FEATURES, features[j])}}
            target = grasp_target(state.objects, state.X_WO, X_WG, cloud.xyz,
                                  scenario.grasp.opening)
            row = dataset.attempt_row(
                scene_seed=seed, round=round_index, attempt=row_index,
                sampler=str(plan.sampler[k]), objects_before=len(state), X_WG=X_WG,
                cost=float(ranked.total[k]), cost_terms=terms, outcome=str(outcome.status),
                reason=outcome.reason, target=target.name, target_size=target.size,
                X_OG=target.X_OG, lifted=outcome.lifted,
                lifted_names=[state.objects[i].name for i in outcome.lifted],
                finger_width=outcome.width_at_close, perceive_wall_s=math.nan,
                select_wall_s=math.nan, execute_wall_s=outcome.timings.total_wall,
                sim_time_s=outcome.timings.sim_time,
                cloud_G=cloud_in_gripper(cloud.xyz, cloud.normals, X_WG))
            dataset.write_attempt(out, row)
            row_index += 1
            summary["labels"] += 1
            if outcome.status is GraspStatus.SUCCESS:
                summary["successes"] += 1
                if best_success is None:
                    best_success = outcome
        if best_success is None:
            summary["stop"] = "no_success"
            break
        gone = set(best_success.lifted) | set(best_success.outside)
        alive = [a for i, a in enumerate(alive) if i not in gone]
        state = remove_lifted(state, best_success, drop_outside=True)
        if scenario.benchmark.settle_between and len(state):
            state, alive = settled_pile(state, alive, summary)
            if state.quality.blew_up:
                summary["stop"] = "blew_up"
                break
    summary["stop"] = summary["stop"] or "stages"
    summary["wall_s"] = time.perf_counter() - t0
    dataset.write_round_marker(out, round_index, summary)
    return summary


def label_grasp(state: SceneState, X_WG: np.ndarray, scenario: Scenario
                ) -> tuple[GraspOutcome, int]:
    """(outcome, objects frozen): one candidate X_WG (4, 4) tried from ``state``, which
    is left as it was; with ``labelling.freeze_far`` the objects out of the gripper's
    reach are welded where they lie."""
    frozen = []
    if scenario.labelling.freeze_far:
        bin_ = station_bins(scenario.scene.bin)[scenario.scene.bin_index]
        # The way in starts above the rim (or the pile) by the trial's clearance; going
        # 0.2 m above the grasp as well only freezes fewer objects.
        top = (max(bin_.p_WB[2] + bin_.rim_height, float(X_WG[2, 3]) + 0.2)
               + scenario.execution.start_clearance)
        frozen = far_objects(state, X_WG, FREEZE_REACH, top, scenario.grasp.pregrasp_distance)
    return run_grasp_trial(state, X_WG, scenario=scenario, frozen=frozen), len(frozen)


def summarize(table, rounds: list[dict], *, wall_s: float, workers: int) -> dict:
    """The labelled set in numbers: labels, outcomes, success by pick and rank, speed."""
    outcome = np.array(table.column("outcome").to_pylist(), dtype=object)
    terms = [dict(t) for t in table.column("cost_terms").to_pylist()]
    pick = np.array([t.get("pick", -1) for t in terms])
    success = outcome == GraspStatus.SUCCESS.value
    walls = {k: sum(r.get("wall", {}).get(k, 0.0) for r in rounds)
             for k in ("scene", "perceive", "plan", "trials")}
    n = len(table)
    return {
        "piles": len(rounds), "stages": sum(r.get("stages", 0) for r in rounds),
        "labels": n, "successes": int(success.sum()),
        "success_rate": float(success.mean()) if n else math.nan,
        "outcomes": {str(k): int(v) for k, v in zip(*np.unique(outcome, return_counts=True))},
        "success_by_pick": {name: [int(success[pick == i].sum()), int((pick == i).sum())]
                            for i, name in enumerate(PICKS)},
        "stops": {s: sum(r.get("stop") == s for r in rounds)
                  for s in sorted({r.get("stop", "") for r in rounds})},
        "wall_s": wall_s, "workers": workers,
        # This invocation's rate (a resumed run counts the rows it did not make too), and
        # the rate per busy worker, from the rounds' own walls (true across resumes).
        "labels_per_wall_s": n / wall_s if wall_s > 0 else math.nan,
        "labels_per_worker_s": n / max(sum(r.get("wall_s", 0.0) for r in rounds), 1e-9),
        "worker_wall_s": walls,
        "feature_version": FEATURE_VERSION, "features": list(FEATURES),
    }


def markdown(summary: dict) -> str:
    """The summary as a markdown table."""
    walls = summary["worker_wall_s"]
    busy = sum(walls.values()) or 1.0
    lines = ["| figure | value |", "|---|---|",
             f"| piles / stages | {summary['piles']} / {summary['stages']} |",
             f"| labelled grasps | {summary['labels']} |",
             f"| successes | {summary['successes']} ({100 * summary['success_rate']:.1f}%) |",
             "| outcomes | " + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items())
             + " |",
             "| success by pick | " + ", ".join(f"{k} {a}/{b}" for k, (a, b)
                                               in summary["success_by_pick"].items()) + " |",
             f"| labels per wall second | {summary['labels_per_wall_s']:.2f} "
             f"({summary['workers']} workers; {summary['labels_per_worker_s']:.2f} per busy "
             "worker) |",
             "| worker time | " + ", ".join(f"{k} {100 * v / busy:.0f}%"
                                           for k, v in walls.items()) + " |"]
    return "\n".join(lines) + "\n"
