"""The ``binpick`` command: thin argparse front ends over library functions.

Each subcommand builds a Scenario from ``--scenario`` plus its overrides and
calls one library function. Errors that binpick raises on purpose are printed
as one line and exit with status 2; nothing else is caught.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from binpick.cli import (
    bench,
    clear,
    contact,
    grasping,
    learning,
    perception,
    report,
    scene,
    tune,
)
from binpick.errors import BinPickError, OutputError
from binpick.io import check_not_input, check_writable
from binpick.runtime import keep_freed_memory

# One module per area; each adds its subparsers and binds them with set_defaults(func=...).
AREAS = (scene, perception, grasping, bench, clear, contact, learning, report, tune)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="binpick", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for area in AREAS:
        area.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    keep_freed_memory()
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    signal.signal(signal.SIGTERM, _terminate)
    try:
        _check_outputs(args)
        return args.func(args)
    except BinPickError as e:
        print(f"binpick {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"binpick {args.command}: interrupted{_resume_hint(args)}", file=sys.stderr)
        return 130
    except Terminated:
        print(f"binpick {args.command}: terminated{_resume_hint(args)}", file=sys.stderr)
        return 143


INPUT_OPTIONS = ("scene", "scenario")
OUTPUT_OPTIONS = ("out", "record")


def _check_outputs(args: argparse.Namespace) -> None:
    """Before any work: no output names one of the command's inputs or another output, and
    a --record file can be written (--out is checked by each command: it may be a folder)."""
    inputs = {f"--{name}": getattr(args, name, None) for name in INPUT_OPTIONS}
    outputs = {f"--{name}": getattr(args, name, None) for name in OUTPUT_OPTIONS}
    for option, path in outputs.items():
        check_not_input(path, inputs, option)
    if outputs["--out"] is not None and outputs["--out"] == outputs["--record"]:
        raise OutputError(f"--out and --record are both {outputs['--out']!r}; expected two "
                          "different files")
    check_writable(outputs["--record"], "--record")


class Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so that the same clean-up runs."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def _resume_hint(args: argparse.Namespace) -> str:
    if not hasattr(args, "resume") or getattr(args, "out", None) is None:
        return ""
    return (f"; the finished rounds are kept in {args.out}: run the same command"
            + ("" if args.resume else " with --resume") + " to continue")

