"""The cameras' copy of a visual mesh: the same surface with far fewer triangles.

RenderEngineVtk rasterises every triangle of a perception geometry, in software on a
machine with no GPU, and each scanned YCB mesh carries 16384 of them: a depth image of
ten YCB objects took 29 ms against 12 ms for ten primitives. The cameras therefore
render a quadric-error decimation of the visual mesh (``fast_simplification``) to
CAMERA_MESH_FACES triangles, which moved the depth of the pixels it covers by under
0.7 mm at the 99th percentile on a 10-object YCB pile; Meshcat keeps the textured
original. The copy is built in memory (Drake's InMemoryMesh), once per file and process.

glTF files are read here (one buffer file or data URI per buffer, triangle primitives,
node transforms), and turned from glTF's y-up to Drake's z-up as Drake does; OBJ files
through Drake's own reader. Other formats, and meshes already this light, render as
they are.
"""

from __future__ import annotations

import base64
import functools
import io
import json
from pathlib import Path

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import InMemoryMesh, Mesh, ReadObjToTriangleSurfaceMesh

from binpick.errors import ModelError

CAMERA_MESH_FACES = 2000

# glTF accessor component types (the spec's enums) and the numpy types they hold.
_COMPONENTS = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC3": 3}
_TRIANGLES = 4
# glTF is y-up; Drake turns a glTF scene +90 degrees about x to make it z-up.
_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def camera_mesh(path: str | Path, faces: int = CAMERA_MESH_FACES) -> Mesh:
    """The mesh the cameras render for the visual mesh file ``path``: a decimated copy
    of at most ``faces`` triangles, or the file itself when it is not glTF or OBJ or
    already has no more triangles than that."""
    path = Path(path)
    text = _decimated_obj(str(path), path.stat().st_mtime_ns, int(faces))
    if text is None:
        return Mesh(str(path))
    return Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".obj", f"{path.stem}_camera.obj")))


@functools.lru_cache(maxsize=64)
def _decimated_obj(path: str, mtime_ns: int, faces: int) -> str | None:
    suffix = Path(path).suffix.lower()
    if suffix == ".gltf":
        V, F = read_gltf_triangles(path)
    elif suffix == ".obj":
        surface = ReadObjToTriangleSurfaceMesh(path)
        V = np.array(surface.vertices())
        F = np.array([t.vertex(i) for t in surface.triangles() for i in range(3)]).reshape(-1, 3)
    else:
        return None
    V, F = merge_duplicate_vertices(V, F)
    if len(F) <= faces:
        return None
    import fast_simplification  # a core dependency; imported only when a mesh is this heavy

    V, F = fast_simplification.simplify(V.astype(np.float32), F.astype(np.int64),
                                        target_reduction=1.0 - faces / len(F))
    return obj_text(np.asarray(V, float), np.asarray(F, np.int64))


def merge_duplicate_vertices(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with vertices at identical positions merged (glTF splits them at texture
    seams, which a decimation would otherwise treat as boundaries and tear open)."""
    unique, inverse = np.unique(V, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[F]


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(N, 3) unit area-weighted vertex normals ((0, 0, 1) where they cancel)."""
    face_n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n = np.stack([np.bincount(F.reshape(-1), np.repeat(face_n[:, j], 3), len(V))
                  for j in range(3)], axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(norm > 0, n / np.where(norm > 0, norm, 1.0), [0.0, 0.0, 1.0])


def obj_text(V: np.ndarray, F: np.ndarray) -> str:
    """Wavefront OBJ text of the triangles F (M, 3) over vertices V (N, 3), with the
    vertex normals Drake requires."""
    out = io.StringIO()
    np.savetxt(out, V, fmt="v %.7g %.7g %.7g")
    np.savetxt(out, vertex_normals(V, F), fmt="vn %.6f %.6f %.6f")
    f1 = F + 1
    np.savetxt(out, np.repeat(f1, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")
    return out.getvalue()


def read_gltf_triangles(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(V (N, 3) m in Drake's z-up frame, F (M, 3) vertex indices) of every triangle
    primitive in a glTF file's default scene, with node transforms applied."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        buffers = [_buffer(path, b) for b in doc.get("buffers", [])]
        scene = doc["scenes"][doc.get("scene", 0)]
        parts = []
        stack = [(i, np.eye(4)) for i in scene.get("nodes", [])]
        while stack:
            i, X_parent = stack.pop()
            node = doc["nodes"][i]
            X = X_parent @ _node_transform(node)
            stack.extend((c, X) for c in node.get("children", []))
            if "mesh" in node:
                for prim in doc["meshes"][node["mesh"]]["primitives"]:
                    parts.append(_primitive(doc, buffers, prim, X))
    except (OSError, ValueError, KeyError, IndexError, TypeError) as e:
        raise ModelError(f"cannot read the glTF mesh {str(path)!r}: "
                         f"{type(e).__name__}: {e}") from None
    if not parts:
        raise ModelError(f"the glTF mesh {str(path)!r} has no triangles in its scene")
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    V = np.concatenate([v for v, _ in parts]) @ _Y_UP_TO_Z_UP.T
    F = np.concatenate([f + o for (_, f), o in zip(parts, offsets)])
    return V, F


def _buffer(gltf: Path, buffer: dict) -> bytes:
    uri = buffer["uri"]
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    return (gltf.parent / uri).read_bytes()


def _node_transform(node: dict) -> np.ndarray:
    """4x4 of a node's ``matrix`` (column-major) or translation, rotation (x, y, z, w
    quaternion) and scale."""
    if "matrix" in node:
        return np.array(node["matrix"], float).reshape(4, 4).T
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    X = np.eye(4)
    X[:3, :3] = R * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), float)
    X[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return X


def _primitive(doc: dict, buffers: list[bytes], prim: dict, X: np.ndarray):
    if prim.get("mode", _TRIANGLES) != _TRIANGLES:
        raise ValueError(f"primitive mode {prim['mode']}; only triangles (4) are read")
    V = _accessor(doc, buffers, prim["attributes"]["POSITION"]).astype(float)
    V = V @ X[:3, :3].T + X[:3, 3]
    if "indices" in prim:
        F = _accessor(doc, buffers, prim["indices"]).astype(np.int64).reshape(-1, 3)
    else:
        F = np.arange(len(V)).reshape(-1, 3)
    return V, F


def _accessor(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    if "sparse" in acc or "bufferView" not in acc:
        raise ValueError(f"accessor {index} is sparse or has no buffer view")
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_COMPONENTS[acc["componentType"]])
    width = _WIDTH[acc["type"]]
    stride = view.get("byteStride", dtype.itemsize * width)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    count = acc["count"]
    raw = np.frombuffer(buffers[view["buffer"]], np.uint8,
                        count=(count - 1) * stride + dtype.itemsize * width, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, (count, dtype.itemsize * width), (stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(count, width)
    return out[:, 0] if width == 1 else out
