"""Options and helpers shared by every subcommand's front end."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from binpick.loader import load_scenario, replace_path
from binpick.spec import Scenario

DEFAULT_SCENARIO = "clutter_3d"
SHIPPED_MODEL_HINT = "the model shipped with binpick (grasping/trained)"
DEFAULT_PLANAR_SCENARIO = "clutter_planar"

# -------------------------------------------------------------- shared options


def _number(parse, what: str, ok, expected: str):
    """An argparse type: ``parse`` the text, then require ``ok(value)``."""
    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"{value}; expected {expected}")
        return value
    return convert


def int_from(low: int, high: int):
    """An argparse type: an integer in [low, high] (sizes are bounded before any work)."""
    return _number(int, "an integer", lambda v: low <= v <= high,
                   f"an integer from {low} to {high}")


positive_int = int_from(1, 10**9)
nonneg_int = int_from(0, 2**63 - 1)
positive_float = _number(float, "a number", lambda v: math.isfinite(v) and v > 0,
                         "a finite number > 0")
nonneg_float = _number(float, "a number", lambda v: math.isfinite(v) and v >= 0,
                       "a number >= 0")


# Exit statuses: 0 done, 2 bad input (a BinPickError), 3 ran but the result failed its
# own quality check (a scene that blew up, spilled or did not settle), 130 / 143
# interrupted by SIGINT / SIGTERM.
SCENE_FAILED = 3


def wait_for_viewer(args: argparse.Namespace) -> None:
    """With --meshcat on a terminal, keep the server up until the user is done."""
    if args.meshcat and sys.stdin.isatty():
        try:
            input("Meshcat is serving; press Enter to exit. ")
        except EOFError:  # Ctrl-D: done as well
            print(file=sys.stderr)


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default=None,
                   help=f"scenario YAML path or name in scenarios/ (default {DEFAULT_SCENARIO})")
    p.add_argument("--seed", type=nonneg_int, default=None, help="override the scenario seed")


def add_scene_input(p: argparse.ArgumentParser, **kw) -> None:
    """--scene FILE, and --allow-local-meshes for scene files whose meshes live elsewhere."""
    p.add_argument("--scene", metavar="YAML", **kw)
    p.add_argument("--allow-local-meshes", action="store_true",
                   help="read visual meshes outside the scene file's folder (file:// URLs); "
                        "they are embedded in --record replays")


def object_set_overrides(args: argparse.Namespace, value: str | None = None,
                         field: str = "scene.objects") -> dict[str, object]:
    """The scenario overrides of --set (or of ``value`` for the selection at ``field``):
    that set alone (the scenario's names and mix would otherwise take precedence)."""
    value = args.object_set if value is None else value
    if value is None:
        return {}
    return {f"{field}.set": value, f"{field}.names": (), f"{field}.mix": {}}


def add_ranker_options(p: argparse.ArgumentParser) -> None:
    """--ranker and --model: how feasible grasp candidates are ranked."""
    p.add_argument("--ranker", choices=("geometric", "learned"), default=None,
                   help="rank grasps by the geometric cost, or re-rank the best of them by a "
                        "learned success model (default: the scenario's grasp.ranker)")
    p.add_argument("--model", default=None, metavar="PATH",
                   help="the learned ranker's model file or folder (binpick train writes "
                        f"one; default with --ranker learned: {SHIPPED_MODEL_HINT})")


def ranker_overrides(args: argparse.Namespace) -> dict[str, object]:
    """The scenario overrides of --ranker and --model; the learned ranker checks its model
    file before any work."""
    from binpick.grasping.learned import load_model, shipped_model

    overrides: dict[str, object] = {"grasp.ranker": args.ranker}
    model = args.model
    if args.ranker == "learned" and model is None:
        model = str(shipped_model())
    if model is not None:
        overrides["grasp.model"] = str(Path(model).expanduser().resolve())
        load_model(overrides["grasp.model"])
    return overrides


def add_executor_options(p: argparse.ArgumentParser, workers_default: int) -> None:
    """--workers, --executor and the Ray options of the commands that run rounds."""
    p.add_argument("--workers", type=int_from(1, 256), default=workers_default,
                   help="rounds run at once (local processes, or Ray tasks)")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local process pool (default) or a Ray cluster (the [ray] extra)")
    p.add_argument("--ray-address", default=None, metavar="ADDRESS",
                   help="the Ray cluster (default: Ray's own discovery, e.g. RAY_ADDRESS or "
                        "a cluster started on this machine, else a local instance)")
    p.add_argument("--ray-cpus-per-task", type=positive_float, default=1.0, metavar="N",
                   help="CPUs each round reserves on the cluster, and its BLAS threads")
    p.add_argument("--ray-ship-models", action="store_true",
                   help="send this machine's models folder (BINPICK_DRAKE_MODELS) with every "
                        "task, for nodes that lack it")


def ray_options_from_args(args: argparse.Namespace):
    from binpick.experiments.ray_executor import RayOptions

    return RayOptions(args.ray_address, args.ray_cpus_per_task, args.ray_ship_models)


def add_viewer_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
    p.add_argument("--meshcat-host", default=None,
                   help="interface Meshcat listens on (default 127.0.0.1, loopback only)")
    p.add_argument("--meshcat-port", type=int_from(1, 65535), default=None)
    p.add_argument("--record", default=None, metavar="HTML",
                   help="write a self-contained HTML replay (implies a Meshcat server)")


def make_meshcat_from_args(args: argparse.Namespace):
    if not (args.meshcat or args.record):
        return None
    from binpick.station.meshcat import DEFAULT_HOST, make_meshcat

    meshcat = make_meshcat(args.meshcat_host or DEFAULT_HOST, args.meshcat_port)
    print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
    return meshcat


def scenario_from_args(args: argparse.Namespace, overrides: dict[str, object],
                       default: str = DEFAULT_SCENARIO) -> Scenario:
    scenario = load_scenario(args.scenario or default)
    if args.seed is not None:
        overrides = {"seed": args.seed, **overrides}
    for path, value in overrides.items():
        if value is not None:
            scenario = replace_path(scenario, path, value)
    scenario.validate()
    check_against_models(scenario)
    return scenario


def check_against_models(scenario: Scenario) -> None:
    """The checks that need the models (bins, cameras, gripper), before any long work."""
    # Deferred: the station modules load pydrake (see the note in binpick.cli.scene).
    from binpick.models.gripper import WSG_50
    from binpick.models.objects import check_names, selection_weights
    from binpick.station.cameras import check_rig_clear_of_bins

    check_names(scenario.physics.masses, "physics.masses")
    if scenario.station.turnover.on:
        selection_weights(scenario.station.turnover.objects, "station.turnover.objects")
    scenario.grasp.validate(max_separation=WSG_50.max_separation)
    check_rig_clear_of_bins(scenario)


class Progress:
    """A tqdm bar driven by (done, total) callbacks from library code.

    The bar appears with the first callback, so input refused before any work starts
    prints its error alone, not under an empty bar."""

    def __init__(self, desc: str, unit: str = "s"):
        self.desc, self.unit, self.bar = desc, unit, None

    def __call__(self, done: float, total: float) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.desc, unit=self.unit, file=sys.stderr,
                            mininterval=0.5,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} "
                                       "{unit} [{elapsed}]")
        if self.bar.total != total:
            self.bar.total = total
        self.bar.update(done - self.bar.n)  # tqdm throttles redraws itself

    def note(self, text: str) -> None:
        """Figures shown after the bar (after its first update)."""
        if self.bar is not None:
            self.bar.set_postfix_str(text)

    def close(self) -> None:
        if self.bar is None:
            return
        self.bar.total = self.bar.n  # work that ends early (a settled pile) is complete
        self.bar.refresh()
        self.bar.close()
