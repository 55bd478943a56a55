"""The report as one self-contained HTML page: figures inlined as PNG data, no scripts,
no network at view time.

``run_page`` reports one run; ``compare_page`` puts two side by side, with the
difference in each rate and whether the 95% intervals overlap.
"""

from __future__ import annotations

import base64
import html
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from binpick.experiments.clearing import piles_emptied_text
from binpick.experiments.stats import Rate, wilson
from binpick.report import figures
from binpick.report.gallery import attempt_image, gallery_rows
from binpick.report.runs import RunData

STYLE = """
body { font-family: system-ui, sans-serif; margin: 24px auto; max-width: 1100px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 13px; margin: 8px 0; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: left; }
th { background: #f4f4f4; } td.num { text-align: right; }
.figs img { margin: 4px; vertical-align: top; }
.gallery { display: flex; flex-wrap: wrap; gap: 8px; }
.card { border: 1px solid #ddd; border-radius: 4px; padding: 4px; width: 250px; font-size: 11px; }
.card img { width: 240px; } .card .outcome { font-weight: bold; }
.note { color: #666; font-size: 12px; }
"""


@dataclass(frozen=True)
class Figure:
    """One headline figure: a rate (with its interval) or a plain value."""

    label: str
    rate: Rate | None = None
    value: str = ""

    def text(self) -> str:
        return str(self.rate) if self.rate is not None else self.value


def headline(run: RunData) -> list[Figure]:
    s = run.summary
    if run.kind == "clear":
        ps = s["pick_success"]
        planning = s["planning_wall_s"]
        return [
            Figure("grasp success (picks)", wilson(ps["successes"], ps["trials"])),
            Figure("objects moved", value=str(s["moved"])),
            Figure("moved per simulated hour", value=f"{s['moved_per_sim_hour']:.0f}"),
            Figure("whole piles emptied", value=piles_emptied_text(s)),
            Figure("attempts to empty a pile",
                   value=", ".join(map(str, s.get("attempts_to_empty_pile", []))) or "-"),
            Figure("directions emptied", value=f"{s['directions_emptied']}/{s['directions']}"),
            Figure("left when a direction was given up", value=", ".join(
                f"{k} {v}" for k, v in s.get("left_when_given_up", {}).items()) or "-"),
            Figure("pushes", value=str(s["pushes"])),
            Figure("drops", value=str(s["drops"])),
            Figure("double picks", value=str(s["double_picks"])),
            Figure("objects lost", value=str(s["lost"])),
            Figure("planning wall s (median / p95)",
                   value=f"{planning['median']:.2f} / {planning['p95']:.2f}"),
            Figure("real-time factor", value=f"{s['rtf']:.2f}"),
            Figure("rounds ended", value=", ".join(
                f"{k} {v}" for k, v in sorted(Counter(s["stop"]).items()))),
        ]
    gsr, dr = s["gsr"], s["dr"]
    planning = s["planning_wall_s"]
    return [
        Figure("grasp success (picks)", wilson(gsr["successes"], gsr["trials"])),
        Figure("declutter (DR)", wilson(dr["successes"], dr["trials"])),
        Figure("grasp attempts", value=str(s["attempts"])),
        Figure("pushes (then a grasp)", value=f"{s['pushes']} ({s['pushes_then_grasp']})"),
        Figure("double picks", value=str(s["double_picks"])),
        Figure("planning ms (median / p95)",
               value=f"{1e3 * planning['median']:.0f} / {1e3 * planning['p95']:.0f}"),
        Figure("rounds ended", value=", ".join(
            f"{k} {v}" for k, v in sorted(s["round_stops"].items()))),
    ]


def _img(data: bytes, alt: str, width: int | None = None) -> str:
    size = f' width="{width}"' if width else ""
    return (f'<img alt="{html.escape(alt)}"{size} '
            f'src="data:image/png;base64,{base64.b64encode(data).decode()}">')


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
                   for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _code(run: RunData) -> str:
    code = run.code
    if code.get("commit"):
        return (f"binpick {code.get('binpick', '?')}, commit {code['commit'][:12]}"
                + (" with uncommitted changes" if code.get("dirty") else ""))
    if code.get("version"):  # written by a benchmark script
        return f"commit {code['version']}"
    if code.get("binpick"):
        return f"binpick {code['binpick']} (not a git checkout)"
    version = run.settings.get("code_version")
    return f"commit {version}" if version else "not recorded (no summary.json with it)"


def settings_rows(run: RunData) -> list[list[str]]:
    sc = run.scenario
    objects = sc.get("scene", {}).get("objects", {})
    rows = [["folder", str(run.folder)], ["kind", {"clear": "iiwa station clearing run",
                                                  "bench": "clutter benchmark (floating WSG 50)"}
                                          [run.kind]],
            ["rounds finished", f"{len(run.rounds)} of {run.settings.get('rounds', '?')}"],
            ["objects per pile", f"{objects.get('count', '?')} ({objects.get('set', '?')})"],
            ["seed", str(sc.get("seed", "?"))],
            ["samplers", ", ".join(sc.get("grasp", {}).get("samplers", [])) or "?"]]
    if run.kind == "clear":
        station = sc.get("station", {})
        rows += [["planner", station.get("planner", {}).get("kind", "?")],
                 ["simulated s per round", str(station.get("sim_time", "?"))]]
    rows += [["code", _code(run)]]
    return rows


def _gallery(run: RunData, failures: int, successes: int, seed: int) -> str:
    separation = float(run.scenario.get("grasp", {}).get("opening", 0.1))
    chosen = gallery_rows(run.rows, failures, successes, np.random.default_rng(seed))
    if not chosen:
        return '<p class="note">No attempt with a grasp pose to draw.</p>'
    cards = []
    for r in chosen:
        terms = sorted(((k, v) for k, v in r["cost_terms"]), key=lambda kv: -abs(kv[1]))[:6]
        term_text = ", ".join(f"{k} {v:.3g}" for k, v in terms)
        colour = figures.OUTCOME_COLOURS.get(r["outcome"], "#333")
        cards.append(
            f'<div class="card">{_img(attempt_image(r, separation), r["outcome"])}'
            f'<div class="outcome" style="color:{colour}">'
            f'{html.escape(r["outcome"])}</div>'
            f'<div>round {r["round"]}, attempt {r["attempt"]}: {html.escape(r["target"] or "?")}'
            f'</div><div>{html.escape(r["reason"])}</div>'
            f'<div class="note">cost {r["cost"]:.3g}; {html.escape(term_text)}</div></div>')
    return ('<p class="note">The cloud near the gripper in its own frame (approach downward, '
            'closing axis left to right), coloured by |n_x| (yellow: the normal lies along '
            'the closing axis); grey: palm and fingers; red dashes: the closing region.</p>'
            f'<div class="gallery">{"".join(cards)}</div>')


def _by_object_table(run: RunData) -> str:
    counts: dict[str, Counter] = {}
    for r in figures.grasp_rows(run.rows):
        counts.setdefault(r["target"] or "(unknown)", Counter())[r["outcome"]] += 1
    rows = []
    for name, c in sorted(counts.items()):
        total = sum(c.values())
        rows.append([name, f"{c.get('success', 0)}/{total}", str(wilson(c.get("success", 0),
                                                                          total)),
                     ", ".join(f"{k} {v}" for k, v in sorted(c.items()))])
    return _table(["object aimed at", "success / attempts", "success (95% CI)", "outcomes"],
                  rows)


def _page(title: str, body: str) -> str:
    made = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><p class=\"note\">Made by binpick report, {made}. "
            "Rates are successes over trials with Wilson 95% intervals.</p>"
            f"{body}</body></html>")


def run_page(run: RunData, *, failures: int = 24, successes: int = 6, seed: int = 0,
             replays: list[tuple[str, str]] = ()) -> str:
    """The report of one run. replays: (label, relative path) of HTML replays to link."""
    numbers = figures.pick_numbers(run.rows)
    figs = [figures.outcomes_by_object(run.rows), figures.failures_by_class(run.rows),
            figures.rate_against(run.rows, lambda r: r["objects_before"],
                                 "objects in the source bin before the attempt",
                                 "Success against pile size"),
            figures.rate_against(run.rows, lambda r: numbers[id(r)],
                                 "grasp attempt number within the round",
                                 "Success against attempt number"),
            figures.time_histograms(run.rows, run.kind)]
    alts = ["outcomes by object", "failures by class", "success against pile size",
            "success against attempt number", "time distributions"]
    body = [f"<h2>Settings</h2>{_table(['setting', 'value'], settings_rows(run))}",
            "<h2>Headline</h2>" + _table(["figure", "value"],
                                          [[f.label, f.text()] for f in headline(run)])]
    if not run.finished:
        body.append('<p class="note">The run has not finished: these figures cover the '
                    "finished rounds' markers and every attempt written so far.</p>")
    if replays:
        links = "".join(f'<li><a href="{html.escape(href)}">{html.escape(label)}</a></li>'
                        for label, href in replays)
        body.append(f"<h2>Meshcat replays</h2><p class=\"note\">Re-simulated from the stored "
                    f"seed.</p><ul>{links}</ul>")
    body.append('<h2>Outcomes and timings</h2><div class="figs">'
                + "".join(_img(f, a) for f, a in zip(figs, alts)) + "</div>")
    body.append(f"<h2>By object</h2>{_by_object_table(run)}")
    body.append(f"<h2>Failure gallery</h2>{_gallery(run, failures, successes, seed)}")
    return _page(f"binpick report: {run.name}", "".join(body))


def _overlap(a: Rate, b: Rate) -> str:
    if not a.trials or not b.trials:
        return "n/a"
    return "yes" if a.low <= b.high and b.low <= a.high else "no"


def compare_page(a: RunData, b: RunData) -> str:
    """Two runs side by side: each figure, B - A for rates, and whether the intervals
    overlap (when they do not, the difference is unlikely to be noise)."""
    fa, fb = headline(a), headline(b)
    rows = []
    by_label = {f.label: f for f in fb}
    for f in fa:
        g = by_label.get(f.label)
        if g is None:
            continue
        if f.rate is not None and g.rate is not None:
            diff = 100 * (g.rate.value - f.rate.value)
            rows.append([f.label, f.text(), g.text(), f"{diff:+.1f} points",
                         _overlap(f.rate, g.rate)])
        else:
            rows.append([f.label, f.text(), g.text(), "", ""])
    if a.kind != b.kind:
        rows.append(["(kinds differ)", a.kind, b.kind, "", ""])
    sa, sb = dict(settings_rows(a)), dict(settings_rows(b))
    settings = [[k, sa.get(k, "-"), sb.get(k, "-")] for k in {**sa, **sb}]
    body = (f"<h2>Settings</h2>{_table(['setting', 'A', 'B'], settings)}"
            "<h2>Figures</h2>"
            + _table(["figure", "A", "B", "B - A", "95% intervals overlap"], rows)
            + '<h2>Outcomes</h2><div class="figs">'
            + _img(figures.compare_outcomes([a, b]), "outcomes of A and B")
            + "</div><h2>By object</h2><div class=\"figs\">"
            + _img(figures.outcomes_by_object(a.rows), "A by object", 520)
            + _img(figures.outcomes_by_object(b.rows), "B by object", 520) + "</div>"
            f"<h3>A: {html.escape(a.name)}</h3>{_by_object_table(a)}"
            f"<h3>B: {html.escape(b.name)}</h3>{_by_object_table(b)}")
    return _page(f"binpick report: {a.name} (A) vs {b.name} (B)", body)
