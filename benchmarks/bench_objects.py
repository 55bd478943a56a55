"""Imported meshes: import time, collision pieces, and how piles of them settle.

Makes a handful of meshes with trimesh (a cube, a sphere, a cylinder, an L and a
T prism, a ring), imports each into a scratch user library
(``binpick objects add``'s code), then drops 5-object piles of each and reports
the quality checks. Writes benchmarks/results/objects.{json,md}.

    python benchmarks/bench_objects.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _meshes import l_prism, prism  # noqa: E402
from _provenance import code_version, describe  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def meshes() -> dict:
    import trimesh

    t = 0.025
    return {
        "cube": trimesh.creation.box((0.05, 0.05, 0.05)),
        "sphere": trimesh.creation.icosphere(subdivisions=3, radius=0.03),
        "cylinder": trimesh.creation.cylinder(radius=0.025, height=0.08, sections=32),
        "l_prism": l_prism(),
        # A T: a stem t wide, 6 cm tall, under a 10 cm bar (a fan from the stem's top).
        "t_prism": prism([(t / 2, 0.06), (0.05, 0.06), (0.05, 0.06 + t), (-0.05, 0.06 + t),
                          (-0.05, 0.06), (-t / 2, 0.06), (-t / 2, 0.0), (t / 2, 0.0)], 0.03),
        "ring": trimesh.creation.torus(major_radius=0.035, minor_radius=0.012,
                                       major_sections=32, minor_sections=16),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    library = Path(tempfile.mkdtemp(prefix="binpick-objects-"))
    os.environ["BINPICK_OBJECTS"] = str(library)
    from binpick.loader import load_scenario
    from binpick.models.mesh_import import import_mesh
    from binpick.scene.drop import generate

    rows = []
    for name, mesh in meshes().items():
        path = library.parent / f"{library.name}_{name}.obj"
        mesh.export(path)
        done = import_mesh(path, f"mesh_{name}", density=500.0)
        piles = []
        for seed in range(args.seeds):
            objects = {"count": 5, "names": [f"mesh_{name}"]}
            scenario = load_scenario({"seed": seed, "scene": {"objects": objects}})
            state = generate(scenario)
            q = state.quality
            piles.append({"passed": q.passed, "at_rest": q.at_rest,
                          "penetration_mm": 1e3 * q.max_penetration,
                          "redropped": len(q.redropped), "wall_s": state.timings.total_wall})
        rows.append({"object": name, "import_wall_s": done.wall_s, "pieces": done.pieces,
                     "convex": done.convex, "volume_cm3": 1e6 * done.volume,
                     "mass_kg": done.mass, "piles": piles})
        print(f"{name}: {done.pieces} pieces, {done.wall_s:.2f} s; piles passed "
              f"{sum(p['passed'] for p in piles)}/{len(piles)}", flush=True)
    result = {"benchmark": "imported objects", "code": code_version(),
              "date": time.strftime("%Y-%m-%d"), "seeds": args.seeds, "rows": rows}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "objects.json").write_text(json.dumps(result, indent=1))
    md = markdown(result)
    (RESULTS / "objects.md").write_text(md)
    print(md)
    return 0


def markdown(result: dict) -> str:
    lines = [f"Imported meshes (made with trimesh, density 500 kg/m^3), {describe(result['code'])}"
             f"; 5-object piles of each from {result['seeds']} seeds (`clutter_3d` physics).", "",
             "| object | collision | import s | piles passed | at rest | max pen. mm | "
             "re-dropped | median settle s |", "|---|---|---:|---|---|---:|---:|---:|"]
    for r in result["rows"]:
        piles = r["piles"]
        kind = "hull" if r["convex"] else f"{r['pieces']} convex pieces"
        lines.append(
            f"| {r['object']} | {kind} | {r['import_wall_s']:.2f} | "
            f"{sum(p['passed'] for p in piles)}/{len(piles)} | "
            f"{sum(p['at_rest'] for p in piles)}/{len(piles)} | "
            f"{max(p['penetration_mm'] for p in piles):.2f} | "
            f"{sum(p['redropped'] for p in piles)} | "
            f"{statistics.median(p['wall_s'] for p in piles):.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
