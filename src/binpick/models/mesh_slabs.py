"""Convex collision pieces cut from a visual mesh, so the fingers touch what the cameras see.

A piece is the convex hull of the mesh's vertices within one of ``slabs`` equal slabs
along the mesh's own z, grown by SLAB_OVERLAP into its neighbours so the pieces
overlap instead of meeting at a crack. Slabs follow a long object's waist and
shoulders where one hull would bridge them. Each hull is decimated (quadric error,
``fast_simplification``) to at most SLAB_HULL_FACES triangles and taken again, so
Drake's hydroelastic and point contact see a light convex piece. On the YCB mustard
bottle, three such pieces lie within 6.7 mm of the scanned surface (p95 3.8 mm) and
the scan within 7.7 mm of them; the SDF's box they replace stood up to 25 mm proud
of it (p95 14.7 mm), in corners no camera could see.

The mesh is a glTF (read as Drake reads it, z-up) or an OBJ, named by a path or a
``package://`` URL; pieces are built once per process.
"""

from __future__ import annotations

import functools

import numpy as np

from binpick.errors import ScenarioError

SLAB_OVERLAP = 0.002  # m
SLAB_HULL_FACES = 100
MAX_SLABS = 8


def mesh_vertices(mesh: str) -> np.ndarray:
    """(N, 3) the vertices of a glTF or OBJ mesh (path or package:// URL), in its frame."""
    from binpick.models.camera_mesh import read_gltf_triangles
    from binpick.models.resolve import resolve_url
    from binpick.models.shapes import read_obj_vertices

    path = resolve_url(mesh) if mesh.startswith("package://") else mesh
    if str(path).lower().endswith(".gltf"):
        return read_gltf_triangles(path)[0]
    return read_obj_vertices(path)


@functools.lru_cache(maxsize=64)
def slab_hull_points(mesh: str, slab: int, slabs: int) -> np.ndarray:
    """(K, 3) m, the vertices of piece ``slab`` (1 to ``slabs``) of ``mesh``'s slabs."""
    import fast_simplification
    from scipy.spatial import ConvexHull

    from binpick.models.shapes import outward_triangles

    if not 1 <= slab <= slabs <= MAX_SLABS:
        raise ScenarioError(f"mesh slab {slab} of {slabs}: expected 1 <= slab <= slabs <= "
                            f"{MAX_SLABS}")
    V = mesh_vertices(mesh)
    cuts = np.linspace(V[:, 2].min(), V[:, 2].max(), slabs + 1)
    P = V[(V[:, 2] >= cuts[slab - 1] - SLAB_OVERLAP) & (V[:, 2] <= cuts[slab] + SLAB_OVERLAP)]
    try:
        hull = ConvexHull(P)
    except Exception as e:  # scipy's QhullError: too few or coplanar points
        raise ScenarioError(f"slab {slab} of {slabs} of {mesh!r} has no volume: {e}") from None
    if len(hull.simplices) > SLAB_HULL_FACES:
        points = hull.points[hull.vertices]
        index = np.zeros(len(hull.points), dtype=np.int64)
        index[hull.vertices] = np.arange(len(hull.vertices))
        # Wound outward, as the decimator expects of a closed surface.
        faces = outward_triangles(points, index[hull.simplices], hull.equations[:, :3])
        V_d, _ = fast_simplification.simplify(
            points, faces, target_reduction=1.0 - SLAB_HULL_FACES / len(faces))
        hull = ConvexHull(V_d)
    return hull.points[hull.vertices]
