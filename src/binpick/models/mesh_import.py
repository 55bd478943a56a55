"""Importing a mesh file (OBJ, STL, PLY, glTF) as a library object.

The collision model is made automatically: the convex hull when the part is
close to convex (its volume at least ``CONVEX_ENOUGH`` of its hull's),
otherwise an approximate convex decomposition (CoACD) into at most
``max_pieces`` hulls; each piece becomes a Drake ``Convex`` with compliant
hydroelastic properties, and the visual is the original mesh (as OBJ). Mass
properties come from the closed mesh's volume and the density (or the given
mass), with the inertia about the centre of mass. trimesh and coacd are the
optional ``[objects]`` extra.
"""

from __future__ import annotations

import io
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.errors import ScenarioError

FORMATS = (".obj", ".stl", ".ply", ".gltf", ".glb")
CONVEX_ENOUGH = 0.95  # volume / hull volume at or above which the hull alone is used
MIN_EXTENT, MAX_EXTENT = 0.005, 1.0  # m: smaller or larger parts are refused (units?)
DEFAULT_DENSITY = 500.0  # kg/m^3, as the procedural primitives
MAX_FILE_BYTES = 200 * 2**20


@dataclass(frozen=True)
class ImportReport:
    name: str
    folder: Path
    pieces: int
    convex: bool  # the hull alone was close enough
    volume: float  # m^3, of the closed mesh
    mass: float
    extents: tuple[float, float, float]
    wall_s: float


def _needs():
    try:
        import trimesh
    except ImportError:
        raise ScenarioError("importing meshes needs the optional extra: "
                            "pip install 'binpick[objects]' (trimesh and coacd)") from None
    return trimesh


def load_mesh(path: str | Path, scale: float = 1.0):
    """The file's single closed triangle mesh, scaled; ScenarioError naming what is wrong."""
    trimesh = _needs()
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ScenarioError(f"{str(path)!r}: expected a mesh file ({', '.join(FORMATS)})")
    if not path.is_file():
        raise ScenarioError(f"{str(path)!r} is not a file")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise ScenarioError(f"{str(path)!r} is {path.stat().st_size / 2**20:.0f} MB; expected "
                            f"at most {MAX_FILE_BYTES // 2**20} MB")
    if not (math.isfinite(scale) and scale > 0):
        raise ScenarioError(f"--scale {scale}; expected a factor > 0")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as e:  # trimesh raises many kinds for unreadable files
        raise ScenarioError(f"{str(path)!r} cannot be read as a mesh: "
                            f"{type(e).__name__}: {str(e)[:160]}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ScenarioError(f"{str(path)!r} holds no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ScenarioError(f"{str(path)!r} has non-finite vertices")
    mesh.apply_scale(scale)
    mesh.merge_vertices()
    extents = mesh.extents
    if extents.max() > MAX_EXTENT:
        raise ScenarioError(f"{str(path)!r} is {extents.max():.4g} m long after --scale "
                            f"{scale:g}; expected at most {MAX_EXTENT} m (millimetre units? "
                            "try --scale 0.001)")
    if extents.max() < MIN_EXTENT:
        raise ScenarioError(f"{str(path)!r} is {1e3 * extents.max():.4g} mm long after --scale "
                            f"{scale:g}; expected at least {1e3 * MIN_EXTENT:g} mm (metres "
                            "given as kilometres? check --scale)")
    if not mesh.is_watertight:
        raise ScenarioError(f"{str(path)!r} is not a closed surface (it is open or "
                            "non-manifold), so it has no volume to weigh; close it first")
    if mesh.volume < 0:
        mesh.invert()  # faces wound inward
    if not mesh.volume > 0:
        raise ScenarioError(f"{str(path)!r} encloses no volume")
    return mesh


def convex_pieces(mesh, max_pieces: int = 8) -> tuple[list, bool]:
    """The collision pieces (trimesh hulls) and whether the hull alone was used."""
    hull = mesh.convex_hull
    if mesh.volume / hull.volume >= CONVEX_ENOUGH:
        return [hull], True
    try:
        import coacd
    except ImportError:
        raise ScenarioError("decomposing a concave mesh needs the optional extra: "
                            "pip install 'binpick[objects]' (coacd)") from None
    trimesh = _needs()
    coacd.set_log_level("error")
    try:
        parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=0.05,
                                max_convex_hull=max_pieces)
    except Exception as e:
        raise ScenarioError(f"the convex decomposition failed: {type(e).__name__}: "
                            f"{str(e)[:160]}") from None
    pieces = [trimesh.Trimesh(v, f).convex_hull for v, f in parts if len(v) >= 4]
    pieces = [p for p in pieces if p.volume > 0]
    if not pieces:
        raise ScenarioError("the convex decomposition returned no piece with volume")
    return pieces, False


def _obj(mesh) -> bytes:
    buffer = io.StringIO()
    buffer.write(mesh.export(file_type="obj", include_normals=True))  # VTK needs them
    return buffer.getvalue().encode()


def import_mesh(path: str | Path, name: str, *, mass: float | None = None,
                density: float | None = None, scale: float = 1.0,
                friction: float | None = None, max_pieces: int = 8,
                folder: Path | None = None, overwrite: bool = False) -> ImportReport:
    """Import ``path`` as user object ``name``; nothing is written unless all of it is."""
    from binpick.models.objects import NAMES, SETS, ObjectSpec, Shape, VisualMesh
    from binpick.models.user_objects import add_object, check_new_name

    t0 = time.perf_counter()
    check_new_name(name, NAMES + tuple(SETS), folder, overwrite)
    if mass is not None and density is not None:
        raise ScenarioError("--mass and --density: give one of them")
    for value, flag in ((mass, "--mass"), (density, "--density")):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"{flag} {value}; expected a value > 0")
    if not 1 <= max_pieces <= 64:
        raise ScenarioError(f"--max-pieces {max_pieces}; expected 1 to 64")
    mesh = load_mesh(path, scale)
    volume = float(mesh.volume)
    mass = float(mass if mass is not None else (density or DEFAULT_DENSITY) * volume)
    # trimesh's tensor is for its density (1 by default) about the centre of mass.
    I = np.asarray(mesh.moment_inertia, float) * (mass / float(mesh.mass))
    pieces, convex = convex_pieces(mesh, max_pieces)
    files = {"visual.obj": _obj(mesh)}
    shapes = []
    for k, piece in enumerate(pieces):
        files[f"piece_{k:02d}.obj"] = _obj(piece)
        shapes.append(Shape("convex", (1.0,), mesh=f"piece_{k:02d}.obj"))
    spec = ObjectSpec(name=name, mass=mass,
                      inertia=tuple(float(v) for v in (I[0, 0], I[1, 1], I[2, 2], I[0, 1],
                                                       I[0, 2], I[1, 2])),
                      collision=tuple(shapes), p_OCm=tuple(float(v) for v in mesh.center_mass),
                      visual=VisualMesh("visual.obj"), friction=friction,
                      description=f"imported from {Path(path).name}: "
                                  f"{len(pieces)} convex piece{'s' if len(pieces) > 1 else ''}, "
                                  f"{mass:.3g} kg")
    extents = tuple(float(v) for v in mesh.extents)
    record = {"source": str(Path(path).resolve()), "scale": scale, "pieces": len(pieces),
              "convex": convex, "volume_m3": volume, "mass_kg": mass, "extents_m": extents}
    where = add_object(spec, files, record, folder, overwrite)
    return ImportReport(name, where, len(pieces), convex, volume, mass, extents,
                        time.perf_counter() - t0)
