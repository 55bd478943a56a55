"""The clutter-removal protocol: one round = one pile, cleared grasp by grasp.

A round drops a pile of ``scene.objects.count`` objects, then loops:
perceive, select a grasp, execute it in physics, remove whatever was lifted.
When no untried grasp passes the post-checks, or after
``benchmark.max_consecutive_failures`` failed attempts in a row, the floating
gripper pushes the pile toward the bin centre and perceives again
(``benchmark.max_pushes`` pushes since the last success). With no push left,
grasps demoted for their pose only (tilted about a level closing axis, tight) are
tried like passing ones, and one that is pitched or failed a cloud check if no
failure came since the last success or push; otherwise the round stops. It also
stops when the bin is empty, or at ``benchmark.max_attempts_per_object`` grasp
attempts per object.
Every attempt and every push is written to the results folder as it ends (see
``dataset``).
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import time
import traceback
from pathlib import Path

import numpy as np

from binpick.errors import ScenarioError
from binpick.experiments import dataset
from binpick.experiments.dataset import PLANNER_ERROR, PUSH, REMOVED_OUTCOMES
from binpick.experiments.grasp_trial import GraspOutcome, GraspStatus, run_grasp_trial
from binpick.experiments.push_trial import PushOutcome, PushStatus, run_push_trial
from binpick.experiments.rest_width import too_wide
from binpick.experiments.target import NO_TARGET, GraspTarget, grasp_target
from binpick.grasping.boxes import OrientedBox
from binpick.grasping.grasp_cloud import cloud_in_gripper
from binpick.grasping.scoring import plan_grasp, pose_distance
from binpick.loader import from_dict
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.perception.pipeline import perceive
from binpick.perception.render import build_rendered_scene
from binpick.planning.fallback import fallback_tiers
from binpick.planning.push import push_stroke
from binpick.runtime import keep_freed_memory
from binpick.scene.drop import generate, settle_state
from binpick.scene.state import QualityReport, SceneState, SceneTimings
from binpick.seeds import Stream
from binpick.spec import Scenario
from binpick.station.cameras import camera_body_boxes
from binpick.station.meshcat import make_meshcat

log = logging.getLogger(__name__)


class RoundStop(enum.StrEnum):
    """Why a round ended (the summary's ``stop``; "no_grasp" carries the plan's status)."""

    EMPTY = "empty"
    CONSECUTIVE_FAILURES = "consecutive_failures"
    ATTEMPT_LIMIT = "attempt_limit"
    NO_GRASP = "no_grasp"
    SCENE_BLEW_UP = "scene_blew_up"
    BLEW_UP = "blew_up"
    PLANNER_ERROR = PLANNER_ERROR


def round_seed(seed: int, round_index: int) -> int:
    """The scene seed of a round, derived from the scenario seed."""
    return int(np.random.SeedSequence([seed, round_index]).generate_state(1)[0] & 0x7FFFFFFF)


def round_scenario(scenario: Scenario, round_index: int) -> Scenario:
    """``scenario`` with the seed of its round ``round_index`` (``round_seed``)."""
    return dataclasses.replace(scenario, seed=round_seed(scenario.seed, round_index))


def run_round(scenario_data: dict, round_index: int, out: Path, *,
              replay: Path | None = None) -> dict:
    """Run one round and write its attempts and marker into ``out``; returns its summary.
    replay: a folder to record each grasp and push trial into, as its own HTML replay
    (``r<round>_a<attempt>.html``)."""
    keep_freed_memory()  # this may be a fresh worker process
    scenario = round_scenario(from_dict(Scenario, scenario_data).validate(), round_index)
    seed = scenario.seed
    bench = scenario.benchmark
    t0 = time.perf_counter()
    state = generate(scenario)
    summary = {"round": round_index, "scene_seed": seed, "scene_status": state.quality.status,
               "objects": len(state), "objects_lost_at_drop": len(state.quality.lost),
               "scene_wall_s": time.perf_counter() - t0, "attempts": 0, "successes": 0,
               "removed": 0,
               "stop": "", "object_names": [o.name for o in state.objects]}
    if state.quality.blew_up:
        summary["stop"] = RoundStop.SCENE_BLEW_UP.value
        dataset.write_round_marker(out, round_index, summary)
        return summary
    if state.quality.lost:  # objects that fell out while settling are not in the pile
        state = state.without(state.quality.lost)
    summary["objects"] = len(state)
    summary["object_names"] = [o.name for o in state.objects]

    rng = scenario.rng(Stream.CLUTTER_GRASP)
    push_rng = scenario.rng(Stream.CLUTTER_PUSH)
    bins = _bins(scenario)
    source = bins[scenario.scene.bin_index]
    obstacles = camera_obstacles(scenario)
    max_attempts = math.ceil(bench.max_attempts_per_object * max(len(state), 1))
    # One camera diagram per round: objects that leave the pile are parked out of view.
    rendered = build_rendered_scene(state, scenario=scenario) if len(state) else None
    alive = list(range(len(state)))  # indices into the rendered scene's objects
    failures, failed = 0, []  # failed: grasps that failed since the last success or push
    pushes, after_push = 0, False  # pushes since the last success; the last event a push?
    summary.update(pushes=0, pushes_then_grasp=0, stop_rule=stop_rule(bench))
    row_index = 0
    meshcat = make_meshcat() if replay is not None else None

    def recording(kind: str) -> dict:
        """Where this attempt's trial records its replay (nothing without ``replay``)."""
        if meshcat is None:
            return {}
        meshcat.Delete()  # the previous trial's drawing
        name = f"r{round_index:05d}_a{row_index:03d}_{kind}.html"
        return {"meshcat": meshcat, "record": str(Path(replay) / name)}

    while True:
        if len(state) == 0:
            summary["stop"] = RoundStop.EMPTY.value
            break
        if summary["attempts"] >= max_attempts:
            summary["stop"] = RoundStop.ATTEMPT_LIMIT.value
            break
        t_perceive = time.perf_counter()
        try:
            rendered.show_only(alive, state.X_WO)
            cloud = perceive(state, scenario=scenario, rendered=rendered).cloud
            t_select = time.perf_counter()
            plan = plan_grasp(cloud, scenario.grasp, rng, bins=bins, obstacles=obstacles)
        except Exception as e:  # a planner bug must not end the whole run
            log.error("round %d attempt %d: planner failed: %s", round_index, row_index, e)
            row = _row(scenario, round_index, row_index, state, np.full((4, 4), np.nan),
                       math.nan, {}, PLANNER_ERROR, f"{type(e).__name__}: {e}"[:500], (),
                       math.nan, time.perf_counter() - t_perceive, 0.0, 0.0, 0.0,
                       np.zeros((0, 6)), NO_TARGET)
            dataset.write_attempt(out, row)
            summary["attempts"] += 1
            summary["stop"] = RoundStop.PLANNER_ERROR.value
            summary["traceback"] = traceback.format_exc(limit=5)
            break
        t_execute = time.perf_counter()
        # Grasps that pass the post-checks come first; demoted ones only once no push is
        # left (planning.fallback).
        tier = plan.top.tier if plan.ok else np.zeros(0, int)
        first = {t: _first_of(plan.top.X_WG, tier == t, failed, scenario.grasp)
                 for t in (0, 1, 2)}
        k = first[0]
        if after_push and k is not None:
            summary["pushes_then_grasp"] += 1
        after_push = False
        stall = ""
        if not plan.ok:
            stall = f"{RoundStop.NO_GRASP.value} ({plan.status})"
        elif all(f is None for f in first.values()):
            stall = f"{RoundStop.NO_GRASP.value} (only failed grasps left)"
        elif k is None:
            stall = f"{RoundStop.NO_GRASP.value} (no untried grasp passes the checks)"
        elif failures >= bench.max_consecutive_failures:
            stall = RoundStop.CONSECUTIVE_FAILURES.value
        if stall:
            roofs = (cloud.normals, WSG_50.pad_width(scenario.grasp.opening))
            stroke = (push_stroke(cloud.xyz, source, bench.push_distance, push_rng,
                                  roofs=roofs)
                      if pushes < bench.max_pushes and len(cloud.xyz) >= bench.push_min_points
                      else None)
            if stroke is not None:
                pushed = run_push_trial(state, stroke, scenario=scenario, **recording("push"))
                X_push = stroke.X_WG(stroke.p_start_W).GetAsMatrix4()
                row = _row(scenario, round_index, row_index, state, X_push, math.nan, {},
                           PUSH, f"{pushed.status} ({stroke.kind} stroke): {stall}"
                           + (f"; {pushed.reason}" if pushed.reason else ""), (), math.nan,
                           t_select - t_perceive, t_execute - t_select,
                           time.perf_counter() - t_execute, pushed.timings.sim_time,
                           np.zeros((0, 6)), NO_TARGET)
                row["sampler"] = PUSH
                dataset.write_attempt(out, row)
                row_index += 1
                pushes, after_push, failures, failed = pushes + 1, True, 0, []
                summary["pushes"] += 1
                gone = set(pushed.outside)
                alive = [a for i, a in enumerate(alive) if i not in gone]
                state = after_push_state(state, pushed)
                if pushed.status is PushStatus.BLEW_UP:
                    summary["stop"] = RoundStop.BLEW_UP.value
                    break
                if bench.settle_between:
                    state, alive = settled_pile(state, alive, summary)
                    if state.quality.blew_up:
                        summary["stop"] = RoundStop.BLEW_UP.value
                        break
                continue
            k = next((first[t] for t in fallback_tiers(failures, bench.max_consecutive_failures)
                      if first[t] is not None), None)
            if k is None:  # no push left, too few points, or none clear of the walls
                summary["stop"] = stall
                break
        X_WG = plan.top.X_WG[k]
        terms = plan.top.record(k)
        if np.isfinite(plan.top_p_success[k]):
            terms["p_success"] = float(plan.top_p_success[k])
        target = grasp_target(state.objects, state.X_WO, X_WG, cloud.xyz,
                              scenario.grasp.opening)
        outcome = run_grasp_trial(state, X_WG, scenario=scenario, cost_terms=terms,
                                  **recording("grasp"))
        t_done = time.perf_counter()
        row = _row(scenario, round_index, row_index, state, X_WG, float(plan.top.total[k]),
                   terms, str(outcome.status), outcome.reason, outcome.lifted,
                   outcome.width_at_close, t_select - t_perceive, t_execute - t_select,
                   t_done - t_execute, outcome.timings.sim_time,
                   cloud_in_gripper(cloud.xyz, cloud.normals, X_WG), target)
        row["sampler"] = str(plan.top_sampler[k])
        dataset.write_attempt(out, row)
        row_index += 1
        summary["attempts"] += 1
        succeeded = row["outcome"] == GraspStatus.SUCCESS
        summary["successes"] = summary.get("successes", 0) + succeeded
        if row["outcome"] in REMOVED_OUTCOMES:
            summary["removed"] += len(outcome.lifted)
        if succeeded:
            failures, failed, pushes = 0, [], 0
        else:
            failures += 1
            failed.append(X_WG)
        gone = set(outcome.lifted) | set(outcome.outside)
        alive = [a for i, a in enumerate(alive) if i not in gone]
        state = remove_lifted(state, outcome, drop_outside=True)
        if outcome.status is GraspStatus.BLEW_UP:
            summary["stop"] = RoundStop.BLEW_UP.value
            break
        if bench.settle_between and len(state) and (outcome.lifted or not state.quality.at_rest):
            state, alive = settled_pile(state, alive, summary)
            if state.quality.blew_up:
                summary["stop"] = RoundStop.BLEW_UP.value
                break
    summary["wall_s"] = time.perf_counter() - t0
    summary["objects_left"] = len(state)
    summary["left"] = [o.name for o in state.objects]
    wide = too_wide(list(state.objects), state.X_WO, WSG_50.pad_width(scenario.grasp.opening))
    summary["left_too_wide"] = [state.objects[i].name for i in wide]
    dataset.write_round_marker(out, round_index, summary)
    return summary


def stop_rule(bench) -> str:
    """The round's recovery and stopping rule in words, for the summary."""
    return (f"push after {bench.max_consecutive_failures} failures in a row or when no "
            f"untried grasp passes the checks, at most {bench.max_pushes} pushes since the "
            "last success; then grasps demoted for their pose only (tilted about a level "
            "closing axis, tight), and one that is pitched or failed a cloud check if no "
            "failure came since; then stop. At most "
            f"{bench.max_attempts_per_object:g} grasp attempts per object")


def _first_of(X_top: np.ndarray, allowed: np.ndarray, failed: list[np.ndarray],
              config) -> int | None:
    """``_first_untried`` among the ``allowed`` (bool) of the top-K; an index into it."""
    index = np.flatnonzero(allowed)
    k = _first_untried(X_top[index], failed, config)
    return None if k is None else int(index[k])


def _first_untried(X_top: np.ndarray, failed: list[np.ndarray], config) -> int | None:
    """Index of the best of the top-K grasps that is no near-duplicate of a failed one.

    A failed grasp often leaves the pile as it was, so planning again would pick
    it again; like a person, the loop tries its next-best idea instead.
    """
    for k in range(len(X_top)):
        if not any(pose_distance(X_top[k:k + 1], X_f, config.dedup_rot_scale)[0]
                   < config.dedup_distance for X_f in failed):
            return k
    return None


def camera_obstacles(scenario: Scenario):
    """The camera bodies as grasp-planner obstacles."""
    return [OrientedBox.from_pose(name, X, size) for name, X, size in camera_body_boxes(scenario)]


def _bins(scenario: Scenario):
    return station_bins(scenario.scene.bin)


def _row(scenario, round_index, attempt, state, X_WG, cost, terms, outcome, reason, lifted,
         width, perceive_s, select_s, execute_s, sim_s, cloud_G, target: GraspTarget) -> dict:
    return dataset.attempt_row(
        scene_seed=scenario.seed, round=round_index, attempt=attempt,
        sampler=",".join(scenario.grasp.samplers), objects_before=len(state), X_WG=X_WG,
        cost=cost, cost_terms=terms, outcome=outcome, reason=reason, target=target.name,
        target_size=target.size, X_OG=target.X_OG, lifted=lifted,
        lifted_names=[state.objects[i].name for i in lifted], finger_width=width,
        perceive_wall_s=perceive_s, select_wall_s=select_s, execute_wall_s=execute_s,
        sim_time_s=sim_s, cloud_G=cloud_G,
    )


def settled_pile(state: SceneState, alive: list[int], summary: dict
                 ) -> tuple[SceneState, list[int]]:
    """The pile simulated to rest (``settle_state``) and the rendered indices of the
    objects still in it; objects that fell out of the bin leave the pile, counted in
    the summary's ``settle_lost``. After a blow-up, the state says so (quality.blew_up)."""
    settled = settle_state(state)
    summary["settles"] = summary.get("settles", 0) + 1
    summary["settle_sim_s"] = summary.get("settle_sim_s", 0.0) + settled.timings.sim_time
    if settled.quality.blew_up:
        return settled, alive
    lost = set(settled.quality.lost)
    if lost:
        summary["settle_lost"] = summary.get("settle_lost", 0) + len(lost)
    return settled.without(lost), [a for i, a in enumerate(alive) if i not in lost]


def after_push_state(state: SceneState, pushed: PushOutcome) -> SceneState:
    """The pile after a push: objects at their new poses, those pushed out removed."""
    moved = dataclasses.replace(state, X_WO=pushed.X_WO_final, q_planar=None)
    return moved.without(pushed.outside)


def remove_lifted(state: SceneState, outcome: GraspOutcome,
                  drop_outside: bool = False) -> SceneState:
    """A new SceneState without the objects ``outcome`` lifted.

    The remaining objects take their poses as simulated at the end of the
    trial. ``drop_outside`` also removes objects that ended outside the bin.
    The quality report describes the remaining objects at the end of the trial;
    after a blow-up it says so (``quality.blew_up``) and the poses are not usable.
    """
    if outcome.X_WO_final.shape != (len(state.objects), 4, 4):
        raise ScenarioError(f"outcome has {outcome.X_WO_final.shape[0]} object poses but the "
                            f"state has {len(state.objects)} objects; expected the same scene")
    removed = set(outcome.lifted) | (set(outcome.outside) if drop_outside else set())
    keep = [i for i in range(len(state.objects)) if i not in removed]
    blew_up = outcome.status is GraspStatus.BLEW_UP
    lost = tuple(k for k, i in enumerate(keep) if i in set(outcome.outside))
    quality = QualityReport(
        at_rest=(not blew_up) and outcome.final_max_speed
        < state.scenario.scene.settle.speed_threshold,
        inside_bin=not lost, max_penetration=outcome.final_penetration, lost=lost,
        blew_up=blew_up, max_speed=outcome.final_max_speed,
        reason=outcome.reason if blew_up else "",
        max_penetration_allowed=state.quality.max_penetration_allowed,
    )
    t = outcome.timings
    return dataclasses.replace(
        state, objects=[state.objects[i] for i in keep],
        X_WO=outcome.X_WO_final[keep].copy().reshape(len(keep), 4, 4), quality=quality,
        timings=SceneTimings(t.build_wall, t.simulate_wall, t.sim_time), q_planar=None,
    )
