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
                   help="re-simulate this round of a clear run into a Meshcat HTML replay "
                        "and link it from the report")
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
    replay = ""
    if args.replay is not None:
        replay = _replay(runs[0], args.replay, args.replay_time, out)
    write_text(out, run_page(runs[0], failures=args.gallery, replay=replay))
    _say(f"report: {out}")
    return 0


def _replay(run, round_index: int, sim_time: float | None, out: Path) -> str:
    """Re-simulate a clear run's round into an HTML replay beside ``out``; its file name."""
    import dataclasses
    import tempfile

    from binpick.errors import OutputError
    from binpick.experiments.clearing import clear_round
    from binpick.loader import from_dict
    from binpick.spec import Scenario
    from binpick.station.meshcat import DEFAULT_HOST, make_meshcat

    if run.kind != "clear":
        raise OutputError("--replay re-simulates rounds of binpick clear runs; a bench run's "
                          "rounds have no replay yet")
    rounds = int(run.settings.get("rounds", 0))
    if not 0 <= round_index < rounds:
        raise OutputError(f"--replay {round_index}: the run has rounds 0 to {rounds - 1}")
    scenario = from_dict(Scenario, run.scenario).validate()
    if sim_time is not None:
        station = dataclasses.replace(scenario.station, sim_time=sim_time)
        scenario = dataclasses.replace(scenario, station=station)
    path = out.with_name(f"{out.stem}_round{round_index}.html")
    _say(f"re-simulating round {round_index} for {scenario.station.sim_time:.0f} s "
         f"simulated -> {path}")
    meshcat = make_meshcat(DEFAULT_HOST, None)
    with tempfile.TemporaryDirectory() as scratch:
        clear_round(scenario, round_index, Path(scratch), meshcat=meshcat, record=str(path))
    return path.name
