"""``binpick perceive``: render a scene with the camera rig and run the point-cloud pipeline."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from binpick.cli.common import (
    Progress,
    add_scenario_options,
    add_scene_input,
    add_viewer_options,
    make_meshcat_from_args,
    scenario_from_args,
    wait_for_viewer,
)
from binpick.io import check_writable, write_text
from binpick.loader import replace_path

# Library modules are imported inside each command: loading them all (pydrake, scipy,
# pyarrow) costs about 0.9 s, which `binpick --help` and argument errors need not pay.


def add_parsers(sub) -> None:

    p = sub.add_parser("perceive", help="render a scene's cameras and process the point cloud")
    add_scenario_options(p)
    add_scene_input(p, default=None,
                    help="a saved SceneState (from `binpick scene`); default: generate one")
    p.add_argument("--bin", dest="bin_index", type=int, choices=(0, 1), default=None,
                   help="which bin's cameras to use (default: the scene's bin)")
    p.add_argument("--method", choices=("pca", "depth_image"), default=None,
                   help="normal estimation method")
    p.add_argument("--neighbourhood", choices=("window", "ball"), default=None,
                   help="depth_image neighbours: the whole pixel window (fastest) or its "
                        "pixels within a 3D ball (kNN-like accuracy, about 2x slower)")
    p.add_argument("--voxel", type=float, default=None, help="voxel size, m")
    p.add_argument("--noise", action="store_true", help="enable seeded depth noise and dropout")
    p.add_argument("--out", default=None, metavar="NPZ", help="write the processed cloud")
    add_viewer_options(p)
    p.set_defaults(func=_perceive)


def _say(*parts, **kwargs) -> None:
    """CLI output (this module is the command line, so it prints)."""
    print(*parts, **kwargs)


def _perceive(args: argparse.Namespace) -> int:
    from binpick.perception.pipeline import perceive
    from binpick.perception.render import build_rendered_scene
    from binpick.scene.state import SceneState

    check_writable(args.out)
    check_writable(args.record, "--record")
    overrides = {"perception.normals.method": args.method,
                 "perception.normals.neighbourhood": args.neighbourhood,
                 "perception.voxel_size": args.voxel}
    if args.noise:
        overrides["perception.noise.enabled"] = True
    if args.scene is not None:
        state = SceneState.load(args.scene, args.allow_local_meshes)
        scenario = state.scenario
        if args.scenario is not None or args.seed is not None:
            # The scene fixes the bins and objects; --scenario supplies the perception section.
            scenario = dataclasses.replace(
                scenario, perception=scenario_from_args(args, {}).perception)

        for path, value in overrides.items():
            if value is not None:
                scenario = replace_path(scenario, path, value)
        scenario = scenario.validate()
    else:
        from binpick.scene.drop import generate

        scenario = scenario_from_args(args, overrides)
        progress = Progress("settling", unit="s sim")
        try:
            state = generate(scenario, progress=progress)
        finally:
            progress.close()
    meshcat = make_meshcat_from_args(args)
    rendered = build_rendered_scene(state, scenario=scenario, meshcat=meshcat)
    result = perceive(state, args.bin_index, rendered=rendered)
    for stage in result.cameras:
        _say(f"{stage.name}: {len(stage.raw)} points, {len(stage.cropped)} cropped, "
              f"{len(stage.cloud)} with normals ({stage.nonfinite} NaN/inf, "
              f"{stage.out_of_range} out of range dropped)")
    t = result.timings_ms
    _say(f"merged {len(result.merged)} -> {len(result.cloud)} points after "
          f"{scenario.perception.voxel_size * 1e3:g} mm voxels, status {result.status}; "
          f"render {result.render_ms:.0f} ms, processing {result.processing_ms:.1f} ms ("
          + ", ".join(f"{k} {v:.1f}" for k, v in t.items() if v > 0) + ")")
    if args.out:
        _say(f"cloud -> {result.cloud.save(args.out)}")
    if meshcat is not None:
        from binpick.viz.perception import draw_stages

        layers = draw_stages(meshcat, result)
        _say(f"Meshcat layers (toggle in the scene tree): {', '.join(layers)}", file=sys.stderr)
        if args.record:
            _say(f"snapshot -> {write_text(args.record, meshcat.StaticHtml())}")
        wait_for_viewer(args)
    return 0 if result.status == "ok" else 1
