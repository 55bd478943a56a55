"""``binpick grasp``: sample and score grasps on a saved scene, print and show the top-K.

Until the perception pipeline is wired in, the cloud comes from
``grasping.synthetic.sample_scene_cloud`` (points on the objects' collision
shapes with analytic normals); the lead will switch this to the camera cloud.
Exit status: 0 when a grasp is found, 1 for "no_grasp" or an empty cloud, 2 on error.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from binpick.cli.common import (
    add_ranker_options,
    add_scenario_options,
    add_scene_input,
    add_viewer_options,
    int_from,
    make_meshcat_from_args,
    positive_int,
    ranker_overrides,
    wait_for_viewer,
)
from binpick.io import check_writable, write_text
from binpick.loader import load_scenario
from binpick.seeds import Stream, generator

# Library modules are imported inside each command: loading them all (pydrake, scipy,
# pyarrow) costs about 0.9 s, which `binpick --help` and argument errors need not pay.


def _say(text: str) -> None:
    """CLI output (this module is the command front end, not library code)."""
    sys.stdout.write(text + "\n")


def add_parsers(sub) -> None:
    from binpick.spec.grasp import SAMPLERS

    p = sub.add_parser(
        "grasp", help="sample and score antipodal grasps on a scene's cloud",
        description="Sample, score and rank grasps on a cloud of a saved scene. The grasp "
                    "section comes from the scene's own scenario unless --scenario is given. "
                    "Exit status 0: grasp found; 1: no_grasp or empty cloud; 2: error.")
    add_scene_input(p, required=True, help="SceneState file written by `binpick scene`")
    add_scenario_options(p)
    p.add_argument("--cloud", choices=("cameras", "synthetic"), default="cameras",
                   help="cameras: the scene rendered by the perception rig (default); "
                        "synthetic: points sampled on the objects' shapes")
    p.add_argument("--points", type=int_from(1, 10_000_000), default=5000,
                   help="points in the synthetic cloud (default 5000)")
    p.add_argument("--sampler", dest="samplers", action="append", choices=SAMPLERS,
                   default=None, help="sampler to run (repeatable; default: the scenario's)")
    p.add_argument("--top-k", type=positive_int, default=None, help="grasps to keep")
    p.add_argument("--alpha", type=float, default=None, help="hand-vertical weight")
    add_ranker_options(p)
    add_viewer_options(p)
    p.add_argument("--out", default=None, help="write the top-K grasps as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from binpick.errors import ScenarioError
    from binpick.grasping.scoring import plan_grasp
    from binpick.grasping.synthetic import sample_scene_cloud
    from binpick.models.bins import station_bins
    from binpick.scene.state import SceneState

    check_writable(args.out)
    check_writable(args.record, "--record")
    state = SceneState.load(args.scene, args.allow_local_meshes)
    scenario = load_scenario(args.scenario) if args.scenario else state.scenario
    if scenario.scene.planar != state.scenario.scene.planar:
        kinds = {True: "planar", False: "3D"}
        raise ScenarioError(f"--scenario {args.scenario!r} is {kinds[scenario.scene.planar]} "
                            f"but the scene is {kinds[state.scenario.scene.planar]}; expected "
                            "a scenario of the scene's kind")
    seed = scenario.seed if args.seed is None else args.seed
    ranking = {path.split(".")[1]: v for path, v in ranker_overrides(args).items()}
    overrides = {k: v for k, v in (("samplers", tuple(args.samplers or ()) or None),
                                   ("top_k", args.top_k), ("alpha", args.alpha),
                                   *ranking.items())
                 if v is not None}
    config = dataclasses.replace(scenario.grasp, **overrides).validate()
    bins = station_bins(state.scenario.scene.bin)
    if args.cloud == "cameras":
        from binpick.experiments.clutter import camera_obstacles
        from binpick.perception.pipeline import perceive

        cloud = perceive(state, scenario=scenario).cloud
        obstacles = camera_obstacles(scenario)
        source = "from the cameras"
    else:
        cloud = sample_scene_cloud(state, generator(seed, Stream.SYNTHETIC_CLOUD),
                                   args.points)
        obstacles = []
        source = "synthetic, from the scene's object shapes"
    result = plan_grasp(cloud, config, generator(seed, Stream.GRASP_SAMPLING), bins=bins,
                        obstacles=obstacles)

    _say(f"cloud: {len(cloud)} points ({source})")
    for name, (n, finite) in result.counts.items():
        _say(f"  {name:10s} {n:6d} candidates, {finite:6d} finite")
    _say(f"status: {result.status}; scored in {1e3 * result.timings.get('score', 0):.1f} ms; "
          f"reasons: {result.reason_counts()}")
    top = result.top
    if len(top):
        _say(f"{'rank':>4} {'sampler':10s} {'total':>8} {'antipodal':>9} {'vertical':>8} "
              f"{'points':>6} {'width_mm':>8}  p_WG (m)")
        learned = np.isfinite(result.top_p_success).any()
        if learned:
            _say(f"ranked by the learned model {config.model} (p: its success probability) "
                 f"in {1e3 * result.timings.get('rank', 0):.1f} ms")
        for k in range(len(top)):
            p = top.X_WG[k, :3, 3]
            _say(f"{k:4d} {result.top_sampler[k]:10s} {top.total[k]:8.2f} "
                  f"{top.antipodal[k]:9.2f} {top.vertical[k]:8.2f} {top.n_between[k]:6d} "
                  f"{1e3 * top.width[k]:8.1f}  [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}]"
                  + (f"  p {result.top_p_success[k]:.2f}" if learned else ""))
    if args.out:
        rows = [{"rank": k, "sampler": str(result.top_sampler[k]), "X_WG": top.X_WG[k].tolist(),
                 "total": float(top.total[k]), "antipodal": float(top.antipodal[k]),
                 "vertical": float(top.vertical[k]), "n_between": int(top.n_between[k]),
                 "width": float(top.width[k]),
                 **({"p_success": float(result.top_p_success[k])}
                    if np.isfinite(result.top_p_success[k]) else {})} for k in range(len(top))]
        write_text(args.out, json.dumps({"status": result.status, "top": rows,
                                         "counts": result.counts}, indent=1))
        _say(f"wrote {args.out}")
    meshcat = make_meshcat_from_args(args)
    if meshcat is not None:
        from binpick.perception.render import build_rendered_scene
        from binpick.viz.grasps import show_result
        from binpick.viz.legend import with_legend

        build_rendered_scene(state, scenario=scenario, meshcat=meshcat)  # bins, objects, view
        legend = show_result(meshcat, cloud, result, config)
        _say("Meshcat layers (toggle in the scene tree): "
             + ", ".join(f"grasp/{name}" for name in legend["layers"]))
        if args.record:
            title = f"binpick grasp: {result.status}, top {len(result.top)}"
            write_text(args.record, with_legend(meshcat.StaticHtml(), title, legend["layers"],
                                                legend["cost_range"]))
            _say(f"replay: {args.record}")
        wait_for_viewer(args)
    return 0 if result.ok else 1
