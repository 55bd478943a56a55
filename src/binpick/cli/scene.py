"""``binpick scene`` and ``binpick objects``: random piles and the object library."""

from __future__ import annotations

import argparse

from binpick.cli.common import (
    DEFAULT_PLANAR_SCENARIO,
    DEFAULT_SCENARIO,
    SCENE_FAILED,
    Progress,
    add_scenario_options,
    add_viewer_options,
    make_meshcat_from_args,
    object_set_overrides,
    positive_int,
    scenario_from_args,
    wait_for_viewer,
)
from binpick.io import check_writable

# Library modules are imported inside each command: loading them all (pydrake, scipy,
# pyarrow) costs about 0.9 s, which `binpick --help` and argument errors need not pay.


def _scene_parser(sub) -> None:
    p = sub.add_parser("scene", help="drop random objects into a bin and simulate them to rest")
    add_scenario_options(p)
    p.add_argument("--objects", type=positive_int, default=None, help="number of objects")
    p.add_argument("--planar", action="store_true",
                   help=f"planar (x, z, theta) scene; default scenario {DEFAULT_PLANAR_SCENARIO}")
    p.add_argument("--set", dest="object_set", default=None,
                   help="object set (ycb, primitives, all) or a single object name")
    p.add_argument("--contact", choices=("hydroelastic", "point", "hydroelastic_with_fallback"),
                   default=None, help="contact model")
    p.add_argument("--sleep", action="store_true",
                   help="resting objects sleep until the whole pile rests (scene.settle.sleep): "
                        "faster on large piles, judged awake; 3D only")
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
    overrides.update(object_set_overrides(args))
    if args.planar:
        overrides["scene.planar"] = True
    if args.sleep:
        overrides["scene.settle.sleep"] = True
    default = DEFAULT_PLANAR_SCENARIO if args.planar else DEFAULT_SCENARIO
    scenario = scenario_from_args(args, overrides, default)
    meshcat = make_meshcat_from_args(args)
    progress = Progress("settling", unit="s sim")
    try:
        state = generate(scenario, meshcat=meshcat, record=args.record, progress=progress)
    finally:
        progress.close()
    path = state.save(args.out)
    q, t = state.quality, state.timings
    lost = ", ".join(f"{i} ({state.objects[i].name})" for i in q.lost) or "none"
    redropped = (f", re-dropped {', '.join(state.objects[i].name for i in q.redropped)} "
                 f"({q.redrop_rounds} round{'s' if q.redrop_rounds > 1 else ''})"
                 if q.redropped else "")
    print(f"{len(state)} objects, seed {state.seed}: {q.status} "
          f"(at rest {q.at_rest}, inside bin {q.inside_bin}, "
          f"max penetration {q.max_penetration * 1e3:.2f} mm, outside the bin: {lost}"
          f"{redropped}) "
          f"in {t.total_wall:.2f} s wall, {t.sim_time:.2f} s simulated -> {path}")
    if args.record:
        print(f"replay: {args.record}")
    wait_for_viewer(args)
    return 0 if q.status == "ok" else SCENE_FAILED


def _objects_parser(sub) -> None:
    p = sub.add_parser("objects", help="list the object library and its sets; "
                                       "`binpick objects add FILE --name N` imports a mesh")
    p.set_defaults(func=_objects)
    actions = p.add_subparsers(dest="action", metavar="add")
    a = actions.add_parser("add", help="import a mesh (OBJ, STL, PLY, glTF) into the user "
                                       "library (needs the [objects] extra)")
    a.add_argument("file", help="the mesh file")
    a.add_argument("--name", required=True, help="the object's name (lower case, digits, _)")
    weight = a.add_mutually_exclusive_group()
    weight.add_argument("--mass", type=float, default=None, help="kg")
    weight.add_argument("--density", type=float, default=None,
                        help="kg/m^3 (default 500, as the primitives)")
    a.add_argument("--scale", type=float, default=1.0,
                   help="factor to metres (0.001 for a file in millimetres)")
    a.add_argument("--friction", type=float, default=None,
                   help="its Coulomb coefficient (default: the scenario's)")
    a.add_argument("--max-pieces", type=int, default=8,
                   help="convex pieces a concave part is decomposed into at most")
    a.add_argument("--replace", action="store_true", help="replace a user object of that name")
    a.set_defaults(func=_objects_add)


def _objects(args: argparse.Namespace) -> int:
    from binpick.models.objects import library
    from binpick.models.user_objects import library_folder

    for entry in library():
        print(f"{entry.name:22s} [{', '.join(entry.sets)}]  {entry.description}")
    print(f"(user library: {library_folder()}; add meshes with `binpick objects add`)")
    return 0


def _objects_add(args: argparse.Namespace) -> int:
    from binpick.models.mesh_import import import_mesh

    done = import_mesh(args.file, args.name, mass=args.mass, density=args.density,
                       scale=args.scale, friction=args.friction, max_pieces=args.max_pieces,
                       overwrite=args.replace)
    kind = "its convex hull" if done.convex else f"{done.pieces} convex pieces"
    print(f"{done.name}: {1e6 * done.volume:.1f} cm^3, {done.mass:.3g} kg, "
          f"{' x '.join(f'{1e3 * e:.0f}' for e in done.extents)} mm, collision {kind}; "
          f"imported in {done.wall_s:.2f} s -> {done.folder}")
    return 0


def add_parsers(sub) -> None:
    _scene_parser(sub)
    _objects_parser(sub)
