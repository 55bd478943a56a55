"""The report's charts, drawn offscreen with matplotlib and returned as PNG bytes.

Every chart is computed from attempt rows (``RunData.rows``); pushes are not
grasp attempts and are left out of the rates.
"""

from __future__ import annotations

import io
from collections import Counter

import matplotlib

matplotlib.use("Agg")  # offscreen: no display is needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from binpick.experiments.dataset import PUSH  # noqa: E402
from binpick.experiments.stats import wilson  # noqa: E402

# One colour per outcome, the same in every chart (success green, failures warm).
OUTCOME_COLOURS = {
    "success": "#2e9d4f", "double_pick": "#8e6bbf", "miss": "#f0a030", "slip": "#d9534f",
    "collision_abort": "#7f4f24", "no_path": "#7a8a99", "planner_error": "#333333",
    "blew_up": "#000000", "push": "#4a90d9",
}
DPI = 90


def grasp_rows(rows: list[dict]) -> list[dict]:
    """The grasp attempts (pushes left out)."""
    return [r for r in rows if r["outcome"] != PUSH]


def png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def _colour(outcome: str) -> str:
    return OUTCOME_COLOURS.get(outcome, "#999999")


def stacked_bars(counts: dict[str, Counter], title: str, stack_order: list[str],
                 colours=None) -> bytes:
    """Horizontal bars, one per key of ``counts``, stacked by ``stack_order``."""
    keys = list(counts)
    fig, ax = plt.subplots(figsize=(7.0, 0.35 * len(keys) + 1.3))
    left = np.zeros(len(keys))
    for part in stack_order:
        values = np.array([counts[k].get(part, 0) for k in keys], float)
        if not values.any():
            continue
        colour = colours(part) if colours else None
        ax.barh(keys, values, left=left, label=part, color=colour)
        left += values
    ax.invert_yaxis()
    ax.set_xlabel("attempts")
    ax.set_title(title, fontsize=10)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="lower right", ncol=2)
    ax.grid(axis="x", alpha=0.3)
    return png(fig)


def outcomes_by_object(rows: list[dict]) -> bytes:
    """Each aimed-at object's attempts, stacked by outcome."""
    picks = grasp_rows(rows)
    counts: dict[str, Counter] = {}
    for r in sorted(picks, key=lambda r: r["target"] or "~"):
        counts.setdefault(r["target"] or "(unknown)", Counter())[r["outcome"]] += 1
    order = [o for o in OUTCOME_COLOURS if any(o in c for c in counts.values())]
    return stacked_bars(counts, "Outcomes by the object aimed at", order, _colour)


def failures_by_class(rows: list[dict]) -> bytes:
    """Each failure class, stacked by the object aimed at."""
    failures = [r for r in grasp_rows(rows) if r["outcome"] != "success"]
    counts: dict[str, Counter] = {}
    for r in failures:
        counts.setdefault(r["outcome"], Counter())[r["target"] or "(unknown)"] += 1
    objects = sorted({r["target"] or "(unknown)" for r in failures})
    cmap = plt.get_cmap("tab20")
    colour = {name: cmap(i % 20) for i, name in enumerate(objects)}
    title = "Failures by class" if failures else "Failures by class: none"
    return stacked_bars(counts or {"(no failed attempt)": Counter()}, title, objects,
                        colour.get)


def rate_against(rows: list[dict], key, xlabel: str, title: str) -> bytes:
    """Success rate (Wilson 95% interval) against an integer ``key(row)``, with counts."""
    groups: dict[int, list[bool]] = {}
    for r in grasp_rows(rows):
        groups.setdefault(int(key(r)), []).append(r["outcome"] == "success")
    xs = sorted(groups)
    fig, ax = plt.subplots(figsize=(5.5, 3.0))
    if xs:
        rates = [wilson(sum(groups[x]), len(groups[x])) for x in xs]
        value = np.array([w.value for w in rates])
        err = np.clip([[w.value - w.low for w in rates], [w.high - w.value for w in rates]],
                      0.0, None)  # an interval's edge can round a hair past its value
        ax.errorbar(xs, 100 * value, yerr=100 * err, fmt="o-", color=_colour("success"),
                    capsize=3)
        for x, v in zip(xs, value):
            ax.annotate(f"n={len(groups[x])}", (x, 100 * v), textcoords="offset points",
                        xytext=(0, -14), ha="center", fontsize=7)
    ax.set_ylim(-5, 105)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success, % (95% CI)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return png(fig)


def pick_numbers(rows: list[dict]) -> dict[int, int]:
    """id(row) -> the grasp attempt's number within its round (1 = first)."""
    seen: Counter = Counter()
    numbers = {}
    for r in grasp_rows(rows):
        seen[r["round"]] += 1
        numbers[id(r)] = seen[r["round"]]
    return numbers


def time_histograms(rows: list[dict], kind: str) -> bytes:
    """Planning wall time, and execution time (wall for the floating rig, simulated for
    the station), per grasp attempt."""
    picks = grasp_rows(rows)
    plan = np.array([r["perceive_wall_s"] + r["select_wall_s"] for r in picks])
    if kind == "clear":
        run, label = np.array([r["sim_time_s"] for r in picks]), "simulated s per attempt"
    else:
        run, label = np.array([r["execute_wall_s"] for r in picks]), "execution wall s"
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 2.8))
    for ax, values, xlabel in ((axes[0], plan, "planning wall s (perceive + select)"),
                               (axes[1], run, label)):
        values = values[np.isfinite(values)]
        if len(values):
            ax.hist(values, bins=min(30, max(5, len(values) // 3)), color="#4a90d9")
            median = float(np.median(values))
            ax.axvline(median, color="k", lw=1)
            ax.set_title(f"median {median:.2f} s, p95 {np.percentile(values, 95):.2f} s",
                         fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("attempts")
        ax.grid(alpha=0.3)
    return png(fig)


def compare_outcomes(runs) -> bytes:
    """Outcome shares of several runs side by side (grouped bars, % of grasp attempts)."""
    outcomes = [o for o in OUTCOME_COLOURS if o != PUSH and any(
        r["outcome"] == o for run in runs for r in run.rows)]
    fig, ax = plt.subplots(figsize=(7.0, 3.0))
    width = 0.8 / max(len(runs), 1)
    for i, run in enumerate(runs):
        picks = grasp_rows(run.rows)
        counts = Counter(r["outcome"] for r in picks)
        share = [100.0 * counts.get(o, 0) / max(len(picks), 1) for o in outcomes]
        ax.bar(np.arange(len(outcomes)) + i * width, share, width,
               label=f"{'AB'[i] if len(runs) == 2 else i}: {run.name}")
    ax.set_xticks(np.arange(len(outcomes)) + 0.4 - width / 2, outcomes, fontsize=8)
    ax.set_ylabel("% of grasp attempts")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return png(fig)
