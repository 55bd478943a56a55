"""Clutter-removal metrics from the attempt table and the round summaries.

GSR (grasp success rate) = successful attempts / attempts. DR (declutter
rate) = objects removed by grasps / objects in the piles. Both come with
their counts and Wilson 95% intervals.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict

import pyarrow as pa

from binpick.experiments.dataset import OUTCOMES, PLANNER_ERROR, PUSH
from binpick.experiments.judge import GraspStatus
from binpick.experiments.stats import by_frequency, percentile, wilson


def summarize(table: pa.Table, rounds: list[dict]) -> dict:
    everything = table.to_pylist()
    rows = [r for r in everything if r["outcome"] != PUSH]  # grasp attempts
    outcomes = Counter(r["outcome"] for r in rows)
    attempts = len(rows)
    objects = sum(r["objects"] for r in rounds)
    removed = sum(r["removed"] for r in rounds)
    planning = [r["perceive_wall_s"] + r["select_wall_s"] for r in rows]
    by_object: dict[str, Counter] = {}
    for r in rows:
        for name in r["lifted_names"] or ["(nothing)"]:
            by_object.setdefault(name, Counter())[r["outcome"]] += 1
    by_target, by_pile = _group(rows, lambda r: r.get("target") or "(unknown)"), _group(
        rows, lambda r: r["objects_before"])
    by_tier = _group(rows, check_tier)
    return {
        "rounds": len(rounds),
        "attempts": attempts,
        "objects": objects,
        "gsr": asdict(wilson(outcomes[GraspStatus.SUCCESS], attempts)),
        "dr": asdict(wilson(min(removed, objects), objects)),
        "double_picks": outcomes[GraspStatus.DOUBLE_PICK],
        "outcomes": {k: outcomes.get(k, 0) for k in OUTCOMES},
        "round_stops": dict(Counter(r["stop"] for r in rounds)),
        "pushes": len(everything) - len(rows),
        "pushes_then_grasp": sum(r.get("pushes_then_grasp", 0) for r in rounds),
        "scene_failures": sum(r["scene_status"] == "blew_up" for r in rounds),
        "objects_lost_at_drop": sum(r["objects_lost_at_drop"] for r in rounds),
        "planning_wall_s": {"median": percentile(planning, 50), "p95": percentile(planning, 95)},
        "execute_wall_s": {"median": percentile((r["execute_wall_s"] for r in rows), 50)},
        "sim_time_per_grasp_s": {"median": percentile((r["sim_time_s"] for r in rows), 50)},
        "outcomes_by_lifted_object": {k: dict(v) for k, v in sorted(by_object.items())},
        "outcomes_by_target": by_target,
        "outcomes_by_objects_before": {str(k): v for k, v in by_pile.items()},
        "outcomes_by_tier": by_tier,
        # What the rounds left in the bin, and of it what lay too wide for any top-down
        # grasp (experiments.rest_width); rounds written before these have neither.
        "left": by_frequency(name for r in rounds for name in r.get("left", ())),
        "left_too_wide": by_frequency(name for r in rounds
                                      for name in r.get("left_too_wide", ())),
        "rounds_left_too_wide": sum(bool(r.get("left_too_wide")) for r in rounds),
    }


def check_tier(row: dict) -> str:
    """The post-check tier of an attempt's grasp and the check that demoted it, e.g. "0"
    (passed every check) or "1 tilted"; "(unknown)" for a row without the terms."""
    terms = dict(row.get("cost_terms") or {})
    if "demoted" not in terms:
        return "(unknown)"
    tier = int(terms["demoted"])
    why = sorted(k.removeprefix("demoted_") for k in terms if k.startswith("demoted_"))
    return f"{tier} {why[0]}" if tier and why else str(tier)


def outcomes_by_tier(table: pa.Table) -> dict:
    """Outcome counts of the grasp attempts of ``table`` per ``check_tier``."""
    rows = table.select(["outcome", "cost_terms"]).to_pylist()  # not the clouds
    return _group([r for r in rows if r["outcome"] != PUSH], check_tier)


def _group(rows: list[dict], key) -> dict:
    """Outcome counts of ``rows`` per ``key(row)``, keys sorted."""
    groups: dict = {}
    for r in rows:
        groups.setdefault(key(r), Counter())[r["outcome"]] += 1
    return {k: dict(groups[k]) for k in sorted(groups)}


def _rate(d: dict) -> str:
    if not d["trials"]:
        return "n/a"
    return (f"{100 * d['successes'] / d['trials']:.1f}% [{100 * d['low']:.1f}, "
            f"{100 * d['high']:.1f}] ({d['successes']}/{d['trials']})")


def markdown_row(label: str, s: dict) -> str:
    o = s["outcomes"]
    return (f"| {label} | {s['rounds']} | {_rate(s['gsr'])} | {_rate(s['dr'])} | "
            f"{s['double_picks']} | {o[GraspStatus.MISS]} | {o[GraspStatus.SLIP]} | "
            f"{o[GraspStatus.COLLISION_ABORT]} | {o[GraspStatus.BLEW_UP] + o[PLANNER_ERROR]} | "
            f"{1e3 * s['planning_wall_s']['median']:.0f} / {1e3 * s['planning_wall_s']['p95']:.0f}"
            f" | {s['sim_time_per_grasp_s']['median']:.2f} |")


MARKDOWN_HEADER = (
    "| run | rounds | GSR (95% CI) | DR (95% CI) | double | miss | slip | collision | "
    "error | plan ms (median / p95) | sim s per grasp |\n"
    "|---|---:|---|---|---:|---:|---:|---:|---:|---|---:|"
)


def markdown(label: str, s: dict) -> str:
    return MARKDOWN_HEADER + "\n" + markdown_row(label, s) + "\n"
