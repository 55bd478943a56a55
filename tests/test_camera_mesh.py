"""The cameras' light copies of visual meshes (models.camera_mesh)."""

import base64
import json

import numpy as np
import pytest
from pydrake.geometry import Mesh
from scipy.spatial import cKDTree

from binpick.errors import ModelError
from binpick.models import camera_mesh as cm
from binpick.models.resolve import resolve_url

URL = "package://drake_models/ycb/meshes/005_tomato_soup_can_textured.gltf"


def _obj_arrays(text: str):
    lines = text.splitlines()
    V = np.array([[float(x) for x in s.split()[1:]] for s in lines if s.startswith("v ")])
    F = np.array([[int(t.split("//")[0]) - 1 for t in s.split()[1:]]
                  for s in lines if s.startswith("f ")])
    return V, F


def test_the_light_copy_keeps_the_scanned_surface_with_an_eighth_of_the_triangles():
    path = resolve_url(URL)
    V, F = cm.merge_duplicate_vertices(*cm.read_gltf_triangles(path))
    assert len(F) == 16384
    text = cm._decimated_obj(str(path), path.stat().st_mtime_ns, cm.CAMERA_MESH_FACES)
    V2, F2 = _obj_arrays(text)
    assert len(F2) <= cm.CAMERA_MESH_FACES and F2.max() < len(V2)
    # Every light vertex lies within a millimetre of the scanned surface (sampled densely),
    # and the outline is the same within a millimetre.
    rng = np.random.default_rng(0)
    w = rng.dirichlet(np.ones(3), size=(len(F), 16))  # (M, 16, 3) barycentric weights
    surface = np.einsum("msk,mkj->msj", w, V[F]).reshape(-1, 3)
    assert cKDTree(surface).query(V2)[0].max() < 1e-3
    np.testing.assert_allclose(V2.min(axis=0), V.min(axis=0), atol=1e-3)
    np.testing.assert_allclose(V2.max(axis=0), V.max(axis=0), atol=1e-3)
    assert isinstance(cm.camera_mesh(path), Mesh)


def test_gltf_is_read_y_up_with_node_transforms_as_drake_does(tmp_path):
    # One triangle in a data URI, under a node moved 1 m along glTF's y (up).
    positions = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0, 0.1]], np.float32)
    indices = np.array([0, 1, 2, 0], np.uint16)  # padded to 4 bytes
    blob = positions.tobytes() + indices.tobytes()
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"translation": [0, 1, 0], "children": [1]}, {"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                      {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
    }
    path = tmp_path / "tri.gltf"
    path.write_text(json.dumps(doc))
    V, F = cm.read_gltf_triangles(path)
    # glTF (x, y, z) is Drake's (x, -z, y): up is z.
    np.testing.assert_allclose(V, [[0, 0, 1], [0.1, 0, 1], [0, -0.1, 1]], atol=1e-7)
    np.testing.assert_array_equal(F, [[0, 1, 2]])
    # A mesh already this light is rendered as it is.
    assert cm._decimated_obj(str(path), 0, cm.CAMERA_MESH_FACES) is None


@pytest.mark.parametrize("text", ["{not json", json.dumps({"scenes": [{"nodes": [0]}]})])
def test_a_broken_gltf_is_a_model_error_naming_the_file(tmp_path, text):
    path = tmp_path / "broken.gltf"
    path.write_text(text)
    with pytest.raises(ModelError, match="broken.gltf"):
        cm.read_gltf_triangles(path)


def test_vertex_normals_point_out_of_a_closed_mesh():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # outward winding
    n = cm.vertex_normals(V, F)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", n, V - V.mean(axis=0)) > 0)


def test_the_cameras_see_the_light_copy_where_they_saw_the_scanned_mesh(monkeypatch):
    # Drake's own reading of the glTF (y-up, node transforms) against ours: the depth
    # images of a soup can lying on bin 0's floor agree to a millimetre.
    from binpick.models import register
    from binpick.models.bins import station_bins
    from binpick.models.objects import make_object
    from binpick.perception.render import build_rendered_scene
    from binpick.scene.state import QualityReport, SceneState
    from test_perception_pipeline import _scenario

    scenario = _scenario()
    X_WO = np.eye(4)
    X_WO[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # lying on its side
    X_WO[:3, 3] = station_bins(scenario.scene.bin)[0].X_WB.multiply(np.array([0.02, 0, 0.034]))
    can = make_object("005_tomato_soup_can", np.random.default_rng(0))
    state = SceneState(scenario, [can], X_WO[None], QualityReport(True, True, 0.0))
    light = [im.depth for im in build_rendered_scene(state).capture(0)]
    monkeypatch.setattr(register, "camera_mesh", lambda path: Mesh(str(path)))
    full = [im.depth for im in build_rendered_scene(state).capture(0)]
    for a, b in zip(light, full):
        seen = np.isfinite(b) & (b < 1.0)  # the can, not the bin beyond
        assert seen.sum() > 500
        both = np.isfinite(a) & np.isfinite(b)
        assert np.array_equal(np.isfinite(a), np.isfinite(b))
        assert np.percentile(np.abs(a[both] - b[both]), 99) < 1e-3
