"""The ``binpick`` command: thin argparse front ends over library functions.

Each subcommand builds a Scenario from ``--scenario`` plus its overrides and
calls one library function. Errors that binpick raises on purpose are printed
as one line and exit with status 2; nothing else is caught.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from binpick.config import Scenario, load_scenario
from binpick.errors import BinPickError, OutputError, ScenarioError
from binpick.runtime import keep_freed_memory

DEFAULT_SCENARIO = "clutter_3d"
DEFAULT_PLANAR_SCENARIO = "clutter_planar"

# -------------------------------------------------------------- shared options


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value}; expected a positive integer")
    return value


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}; expected an integer >= 0")
    return value


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default=None,
                   help=f"scenario YAML path or name in scenarios/ (default {DEFAULT_SCENARIO})")
    p.add_argument("--seed", type=_nonneg_int, default=None, help="override the scenario seed")


def add_viewer_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
    p.add_argument("--meshcat-host", default=None,
                   help="interface Meshcat listens on (default 127.0.0.1, loopback only)")
    p.add_argument("--meshcat-port", type=_positive_int, default=None)
    p.add_argument("--record", default=None, metavar="HTML",
                   help="write a self-contained HTML replay (implies a Meshcat server)")


def make_meshcat_from_args(args: argparse.Namespace):
    if not (args.meshcat or args.record):
        return None
    from binpick.viz.meshcat import DEFAULT_HOST, make_meshcat

    meshcat = make_meshcat(args.meshcat_host or DEFAULT_HOST, args.meshcat_port)
    print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
    return meshcat


def check_writable(path: str | None, what: str = "--out") -> None:
    """Fail before any long work if ``path`` cannot be written."""
    if path is None:
        return
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{what} {path!r}: cannot create folder {str(parent)!r}: "
                          f"{e.strerror}") from None
    if target.is_dir():
        raise OutputError(f"{what} {path!r} is a folder; expected a file path")
    import os

    if not os.access(parent, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise OutputError(f"{what} {path!r} is not writable")


def replace_path(obj, path: str, value):
    """dataclasses.replace along a dotted path, e.g. ('scene.objects.count', 20)."""
    head, _, rest = path.partition(".")
    if not rest:
        return dataclasses.replace(obj, **{head: value})
    return dataclasses.replace(obj, **{head: replace_path(getattr(obj, head), rest, value)})


def scenario_from_args(args: argparse.Namespace, overrides: dict[str, object],
                       default: str = DEFAULT_SCENARIO) -> Scenario:
    scenario = load_scenario(args.scenario or default)
    if args.seed is not None:
        overrides = {"seed": args.seed, **overrides}
    for path, value in overrides.items():
        if value is not None:
            scenario = replace_path(scenario, path, value)
    return scenario.validate()


class _Progress:
    """A tqdm bar driven by (done, total) callbacks from library code."""

    def __init__(self, desc: str, unit: str = "s"):
        from tqdm import tqdm

        self.bar = tqdm(total=1.0, desc=desc, unit=unit, file=sys.stderr, mininterval=0.5,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} "
                                   "{unit} [{elapsed}]")

    def __call__(self, done: float, total: float) -> None:
        if self.bar.total != total:
            self.bar.total = total
        self.bar.update(done - self.bar.n)  # tqdm throttles redraws itself

    def close(self) -> None:
        self.bar.total = self.bar.n  # work that ends early (a settled pile) is complete
        self.bar.refresh()
        self.bar.close()


# ---------------------------------------------------------------- subcommands


def _scene_parser(sub) -> None:
    p = sub.add_parser("scene", help="drop random objects into a bin and simulate them to rest")
    add_scenario_options(p)
    p.add_argument("--objects", type=_positive_int, default=None, help="number of objects")
    p.add_argument("--planar", action="store_true",
                   help=f"planar (x, z, theta) scene; default scenario {DEFAULT_PLANAR_SCENARIO}")
    p.add_argument("--set", dest="object_set", default=None,
                   help="object set (ycb, primitives, all) or a single object name")
    p.add_argument("--contact", choices=("hydroelastic", "point", "hydroelastic_with_fallback"),
                   default=None, help="contact model")
    add_viewer_options(p)
    p.add_argument("--out", default="scene.yaml", help="where to write the SceneState")
    p.set_defaults(func=_scene)


def _scene(args: argparse.Namespace) -> int:
    from binpick.scene.drop import generate

    check_writable(args.out)
    overrides: dict[str, object] = {
        "scene.objects.count": args.objects,
        "physics.contact_model": args.contact,
    }
    if args.object_set is not None:
        overrides.update({"scene.objects.set": args.object_set, "scene.objects.names": (),
                          "scene.objects.mix": {}})
    if args.planar:
        overrides["scene.planar"] = True
    default = DEFAULT_PLANAR_SCENARIO if args.planar else DEFAULT_SCENARIO
    scenario = scenario_from_args(args, overrides, default)
    meshcat = make_meshcat_from_args(args)
    progress = _Progress("settling", unit="s sim")
    try:
        state = generate(scenario, meshcat=meshcat, record=args.record, progress=progress)
    finally:
        progress.close()
    path = state.save(args.out)
    q, t = state.quality, state.timings
    lost = ", ".join(f"{i} ({state.objects[i].name})" for i in q.lost) or "none"
    print(f"{len(state)} objects, seed {state.seed}: {q.status} "
          f"(at rest {q.at_rest}, inside bin {q.inside_bin}, "
          f"max penetration {q.max_penetration * 1e3:.2f} mm, outside the bin: {lost}) "
          f"in {t.total_wall:.2f} s wall, {t.sim_time:.2f} s simulated -> {path}")
    if args.record:
        print(f"replay: {args.record}")
    if args.meshcat and sys.stdin.isatty():
        input("Meshcat is serving; press Enter to exit. ")
    return 0


def _objects_parser(sub) -> None:
    p = sub.add_parser("objects", help="list the object library and its sets")
    p.set_defaults(func=_objects)


def _objects(args: argparse.Namespace) -> int:
    from binpick.models.objects import library

    for entry in library():
        print(f"{entry.name:22s} [{', '.join(entry.sets)}]  {entry.description}")
    return 0


# Each entry adds subparsers to ``sub`` and binds them with set_defaults(func=...).
# Areas keep their own commands in ``binpick.<area>.commands.add_parsers``.
PARSERS = [_scene_parser, _objects_parser]
AREA_COMMANDS = [
    "binpick.contact.commands",
    "binpick.perception.commands",
    "binpick.grasping.commands",
    "binpick.experiments.commands",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="binpick", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    import importlib

    for add in PARSERS:
        add(sub)
    for module in AREA_COMMANDS:
        importlib.import_module(module).add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    keep_freed_memory()
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except (BinPickError, ScenarioError) as e:
        print(f"binpick {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
