"""``binpick report``: one self-contained HTML page for a run, or two runs compared."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from binpick.cli.common import int_from, positive_float

# Library modules are imported inside the command (matplotlib and pydrake load slowly).


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:
    p = sub.add_parser("report", help="an HTML report of a bench or clear run (rates, "
                                      "failures by object and class, timings, a failure "
                                      "gallery), or two runs side by side")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR",
                   help="the --out folder of binpick bench or binpick clear; two to compare")
    p.add_argument("--out", default=None, metavar="HTML",
                   help="the report file (default: RUN_DIR/report.html, or compare.html "
                        "beside the first run)")
    p.add_argument("--gallery", type=int_from(0, 1000), default=24,
                   help="failed attempts drawn in the gallery (plus a sample of successes)")
    p.add_argument("--replay", type=int_from(0, 100_000), default=None, metavar="ROUND",
                   help="re-simulate this round from its stored seed into Meshcat HTML "
                        "replays (one per attempt of a bench round) linked from the report")
    p.add_argument("--replay-time", type=positive_float, default=None, metavar="S",
                   help="simulated seconds of the replay (default: the round's own)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from binpick.errors import OutputError
    from binpick.io import check_writable, write_text
    from binpick.report.page import compare_page, run_page
    from binpick.report.runs import load_run

    if len(args.runs) > 2:
        raise OutputError(f"{len(args.runs)} run folders given; a report shows one run, or "
                          "compares two")
    folders = [Path(f) for f in args.runs]
    runs = [load_run(f) for f in folders]
    if args.out is not None:
        out = Path(args.out)
    else:
        out = folders[0] / "report.html" if len(runs) == 1 else folders[0].parent / \
            f"compare_{runs[0].name}_{runs[1].name}.html"
    if out.is_dir() or any(out.resolve() == f.resolve() for f in folders):
        raise OutputError(f"--out {str(out)!r} is a folder; expected an HTML file to write")
    check_writable(str(out), "--out")
    if len(runs) == 2:
        if args.replay is not None:
            raise OutputError("--replay shows one run: report it alone")
        write_text(out, compare_page(*runs))
        _say(f"report: {out}")
        return 0
    replays = []
    if args.replay is not None:
        replays = _replay(runs[0], args.replay, args.replay_time, out)
    write_text(out, run_page(runs[0], failures=args.gallery, replays=replays))
    _say(f"report: {out}")
    return 0


def _replay(run, round_index: int, sim_time: float | None, out: Path) -> list[tuple[str, str]]:
    """Re-simulate a round of ``run`` from its stored seed into HTML replays beside ``out``:
    one for a clear round, one per attempt for a bench round. Returns (label, file) links,
    each label saying whether the re-simulated attempt matched the stored one."""
    import dataclasses
    import tempfile

    from binpick.errors import OutputError
    from binpick.experiments import dataset
    from binpick.experiments.clearing import clear_round
    from binpick.experiments.clutter import run_round
    from binpick.loader import from_dict
    from binpick.spec import Scenario
    from binpick.station.meshcat import DEFAULT_HOST, make_meshcat

    rounds = int(run.settings.get("rounds", 0))
    if not 0 <= round_index < rounds:
        raise OutputError(f"--replay {round_index}: the run has rounds 0 to {rounds - 1}")
    if run.kind == "bench" and sim_time is not None:
        raise OutputError("--replay-time is for clear runs: a bench round ends by itself")
    stored = [r for r in run.rows if r["round"] == round_index]
    with tempfile.TemporaryDirectory() as scratch:
        if run.kind == "clear":
            scenario = from_dict(Scenario, run.scenario).validate()
            if sim_time is not None:
                station = dataclasses.replace(scenario.station, sim_time=sim_time)
                scenario = dataclasses.replace(scenario, station=station)
            path = out.with_name(f"{out.stem}_round{round_index}.html")
            _say(f"re-simulating round {round_index} for {scenario.station.sim_time:.0f} s "
                 f"simulated -> {path}")
            clear_round(scenario, round_index, Path(scratch), meshcat=make_meshcat(
                DEFAULT_HOST, None), record=str(path))
            return [(f"round {round_index} ({scenario.station.sim_time:.0f} s simulated)",
                     path.name)]
        folder = out.with_name(f"{out.stem}_round{round_index}")
        folder.mkdir(parents=True, exist_ok=True)
        _say(f"re-simulating round {round_index} ({len(stored)} attempts) -> {folder}/")
        run_round(run.scenario, round_index, Path(scratch), replay=folder)
        again = dataset.consolidate(Path(scratch)).to_pylist()
    links = []
    for row in again:
        kind = "push" if row["outcome"] == "push" else "grasp"
        name = f"r{round_index:05d}_a{row['attempt']:03d}_{kind}.html"
        same = (row["attempt"] < len(stored)
                and stored[row["attempt"]]["outcome"] == row["outcome"]
                and stored[row["attempt"]]["X_WG"] == row["X_WG"])
        links.append((f"attempt {row['attempt']}: {row['outcome']}"
                      + ("" if same else " (differs from the stored attempt)"),
                      f"{folder.name}/{name}"))
    return links
