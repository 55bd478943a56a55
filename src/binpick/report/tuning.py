"""The tuning lab's report: the best parameters, the final state against the target,
one plot per parameter (the final state's error as only that parameter moves), and the
time-step study, as PNG plots and a markdown summary in the search folder."""

from __future__ import annotations

import math
from pathlib import Path

from binpick.experiments.tuning import TaskRun
from binpick.io import atomic_write, write_text
from binpick.provenance import code_info
from binpick.report.figures import plt, png
from binpick.spec.tuning import TuneTask

UNSTABLE_MARK = "unstable"


def _status(run: TaskRun) -> str:
    if run.blew_up:
        return "blew up"
    if math.isinf(run.error):
        return run.reason or "invalid"
    return "met" if run.met else f"{100 * run.error:.1f} cm off"


def _plot_runs(ax, xs, runs: list[TaskRun], log: bool, xlabel: str, categorical=False):
    finite = [(x, r.error) for x, r in zip(xs, runs) if math.isfinite(r.error)]
    top = max([e for _, e in finite] + [0.01]) * 1.2
    positions = range(len(xs)) if categorical else xs
    for x, r in zip(positions, runs):
        if math.isinf(r.error):
            ax.plot(x, 100 * top, "kx", ms=8)
        else:
            ax.plot(x, 100 * r.error, "o", color="#2e9d4f" if r.met else "#d9534f")
    if finite and not categorical:
        ax.plot([x for x, _ in finite], [100 * e for _, e in finite], "-", color="#999999",
                lw=0.8, zorder=0)
    if categorical:
        ax.set_xticks(list(positions), [str(x) for x in xs])
    elif log:
        ax.set_xscale("log")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("error beyond the target, cm")
    ax.grid(alpha=0.3)
    ax.set_title("green: met, red: missed, x: unstable or left the scene", fontsize=8)


def write_report(task: TuneTask, out: Path, runs: list[TaskRun], best: TaskRun,
                 sweeps: dict[str, list[TaskRun]], steps: list[TaskRun]) -> Path:
    """Plots and ``report.md`` in ``out``; returns the markdown's path."""
    out = Path(out)
    by_name = {p.name: p for p in task.parameters}
    code = code_info()
    made = f"binpick {code['binpick']}" + (f", commit {code['commit'][:12]}"
                                            + (" with uncommitted changes" if code["dirty"]
                                               else "") if code["commit"] else "")
    lines = [f"# Tuning `{task.name}`", "", " ".join(task.description.split()), "",
             f"{len(runs)} evaluations, {sum(r.met for r in runs)} met the target ({made}).",
             ""]
    verdict = ("meets the target" if best.met else
               f"does not meet the target: the best found is {100 * best.error:.1f} cm off"
               if math.isfinite(best.error) else "found no stable parameter set")
    lines += [f"**Best parameters** ({verdict}): "
              + ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in best.params.items()), ""]
    t = task.target
    if t.kind == "region":
        lines += [f"Target: `{t.body}`'s final position in the {t.frame} frame within "
                  f"[{', '.join(f'{v:g}' for v in t.low)}] to "
                  f"[{', '.join(f'{v:g}' for v in t.high)}] m; the best ends at "
                  f"[{', '.join(f'{v:.4f}' for v in best.measured)}] m.", ""]
    else:
        moved = f"{1e3 * best.measured[0]:.1f} mm" if best.measured else "n/a"
        lines += [f"Target: no body moves more than {1e3 * t.tolerance:g} mm; with the best "
                  f"parameters the largest displacement is {moved}.", ""]
    lines += ["## How each parameter moves the final state", "",
              "Each plot moves one parameter across its range, the others at the best set.",
              "", "| parameter | range | error across the range (cm) | met at |",
              "|---|---|---|---|"]
    for name, sweep in sweeps.items():
        p = by_name[name]
        xs = [r.params[name] for r in sweep]
        fig, ax = plt.subplots(figsize=(5.0, 3.0))
        _plot_runs(ax, xs, sweep, p.log, name, p.categorical)
        atomic_write(out / f"sensitivity_{name}.png", lambda f, fig=fig: f.write_bytes(png(fig)))
        errors = [100 * r.error for r in sweep if math.isfinite(r.error)]
        span = f"{min(errors):.1f} to {max(errors):.1f}" if errors else "all unstable"
        unstable = sum(math.isinf(r.error) for r in sweep)
        met = ", ".join(f"{x:.3g}" if isinstance(x, float) else str(x)
                        for x, r in zip(xs, sweep) if r.met) or "none"
        rng = ", ".join(p.values) if p.categorical else f"{p.low:g} to {p.high:g}"
        lines.append(f"| {name} | {rng} | {span}"
                     + (f" ({unstable} unstable)" if unstable else "") + f" | {met} |")
    lines += ["", "![sensitivity](" + ")  ![sensitivity](".join(
        f"sensitivity_{n}.png" for n in sweeps) + ")", "",
        "## Time step", "", "The best parameters at each time step.", "",
        "| time step (ms) | status | error (cm) | sim wall (s) |", "|---:|---|---:|---:|"]
    for r in steps:
        err = f"{100 * r.error:.2f}" if math.isfinite(r.error) else "-"
        lines.append(f"| {1e3 * r.params['time_step']:g} | {_status(r)} | {err} | "
                     f"{r.wall_s:.2f} |")
    stable = [r.params["time_step"] for r in steps if math.isfinite(r.error)]
    unstable = [r.params["time_step"] for r in steps if math.isinf(r.error)]
    if unstable:
        first = min(unstable)
        below = [s for s in stable if s < first]
        lines += ["", f"Unstable from {1e3 * first:g} ms"
                  + (f" (the largest stable step below it: {1e3 * max(below):g} ms)."
                     if below else ".")]
    fig, ax = plt.subplots(figsize=(5.0, 3.0))
    _plot_runs(ax, [r.params["time_step"] for r in steps], steps, True, "time step, s")
    atomic_write(out / "time_step.png", lambda f: f.write_bytes(png(fig)))
    lines += ["", "![time step](time_step.png)", "",
              "## Best evaluations of the search", "",
              "| " + " | ".join(p.name for p in task.parameters) + " | status |",
              "|" + "---|" * (len(task.parameters) + 1)]
    for r in sorted(runs, key=lambda r: r.error)[:10]:
        cells = [f"{r.params[p.name]:.4g}" if isinstance(r.params[p.name], float)
                 else str(r.params[p.name]) for p in task.parameters]
        lines.append("| " + " | ".join(cells) + f" | {_status(r)} |")
    return write_text(out / "report.md", "\n".join(lines) + "\n")


