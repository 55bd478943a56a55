"""Importing meshes as objects: mass properties, collision pieces, settling, bad input."""

import json
import math

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("coacd")

from _meshes import l_prism  # noqa: E402
from binpick.cli import main  # noqa: E402
from binpick.errors import ScenarioError  # noqa: E402
from binpick.models.mesh_import import import_mesh  # noqa: E402
from binpick.models.objects import all_names, make_object  # noqa: E402
from binpick.models.user_objects import MANIFEST, user_objects  # noqa: E402


@pytest.fixture
def library(tmp_path, monkeypatch):
    folder = tmp_path / "library"
    monkeypatch.setenv("BINPICK_OBJECTS", str(folder))
    return folder


def _within(a, b, rel=0.01):
    return abs(a - b) <= rel * abs(b)


def test_a_cube_and_a_sphere_get_the_analytic_volume_mass_and_inertia(tmp_path, library):
    a, m = 0.05, 0.2
    trimesh.creation.box((a, a, a)).export(tmp_path / "cube.stl")
    done = import_mesh(tmp_path / "cube.stl", "cube", mass=m)
    assert done.convex and done.pieces == 1 and _within(done.volume, a ** 3)
    cube = make_object("cube", np.random.default_rng(0))
    assert _within(cube.mass, m)
    for I in cube.inertia[:3]:
        assert _within(I, m * a * a / 6)
    assert max(abs(v) for v in cube.inertia[3:]) < 1e-12
    r, rho = 0.03, 800.0
    trimesh.creation.icosphere(subdivisions=4, radius=r).export(tmp_path / "ball.ply")
    done = import_mesh(tmp_path / "ball.ply", "ball", density=rho)
    ball = make_object("ball", np.random.default_rng(0))
    V = 4 / 3 * math.pi * r ** 3
    assert _within(done.volume, V) and _within(ball.mass, rho * V)
    for I in ball.inertia[:3]:
        assert _within(I, 0.4 * ball.mass * r * r)
    assert {"cube", "ball"} <= set(all_names()) and set(user_objects()) == {"ball", "cube"}


def test_an_l_shaped_part_is_decomposed_and_settles_on_the_floor(tmp_path, library):
    from binpick.loader import load_scenario
    from binpick.scene.drop import generate

    l_prism().export(tmp_path / "ell.obj")
    done = import_mesh(tmp_path / "ell.obj", "ell", mass=0.15)
    assert not done.convex and done.pieces > 1
    ell = make_object("ell", np.random.default_rng(0))
    assert all(s.kind == "convex" for s in ell.collision)
    scenario = load_scenario({"seed": 2, "scene": {"objects": {"count": 3, "names": ["ell"]}}})
    state = generate(scenario)
    q = state.quality
    assert q.passed and q.at_rest and q.max_penetration < 0.002, q
    # Resting on the floor: its lowest point is within a few millimetres of it.
    assert np.all(state.X_WO[:, 2, 3] < 0.1)


def test_scenarios_name_user_objects_in_names_mix_and_the_user_set(tmp_path, library):
    from binpick.models.objects import selection_weights
    from binpick.spec import ObjectSelection

    trimesh.creation.box((0.04, 0.04, 0.06)).export(tmp_path / "b.obj")
    import_mesh(tmp_path / "b.obj", "brick_a")
    assert selection_weights(ObjectSelection(count=2, set="user")) == {"brick_a": 1.0}
    mixed = selection_weights(ObjectSelection(count=2, mix={"brick_a": 1.0, "box": 1.0}))
    assert mixed == {"brick_a": 0.5, "box": 0.5}
    assert main(["objects"]) == 0


def test_bad_meshes_are_refused_with_the_reason_and_nothing_is_written(tmp_path, library,
                                                                        capsys):
    trimesh.creation.box((0.05, 0.05, 0.05)).export(tmp_path / "ok.obj")
    import_mesh(tmp_path / "ok.obj", "ok")
    before = (library / MANIFEST).read_text()
    open_box = trimesh.creation.box((0.05, 0.05, 0.05))
    open_box.update_faces(np.arange(len(open_box.faces)) > 1)  # one side missing
    open_box.export(tmp_path / "open.obj")
    (tmp_path / "empty.obj").write_text("")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh")
    trimesh.creation.box((100.0, 1.0, 1.0)).export(tmp_path / "huge.obj")
    trimesh.creation.box((1e-4, 1e-4, 1e-4)).export(tmp_path / "tiny.obj")
    cases = [
        (["objects", "add", str(tmp_path / "open.obj"), "--name", "a"], "not a closed surface"),
        (["objects", "add", str(tmp_path / "empty.obj"), "--name", "a"], "empty.obj"),
        (["objects", "add", str(tmp_path / "junk.stl"), "--name", "a"], "junk.stl"),
        (["objects", "add", str(tmp_path / "huge.obj"), "--name", "a"], "100 m long"),
        (["objects", "add", str(tmp_path / "tiny.obj"), "--name", "a"], "0.1 mm long"),
        (["objects", "add", str(tmp_path / "ok.obj"), "--name", "box"], "library object"),
        (["objects", "add", str(tmp_path / "ok.obj"), "--name", "ok"], "already has 'ok'"),
        (["objects", "add", str(tmp_path / "ok.obj"), "--name", "Bad Name"], "lower-case"),
        (["objects", "add", str(tmp_path / "ok.txt"), "--name", "a"], "expected a mesh file"),
        (["objects", "add", str(tmp_path / "ok.obj"), "--name", "a", "--scale", "-1"],
         "--scale -1"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert (library / MANIFEST).read_text() == before
    assert sorted(p.name for p in library.iterdir()) == [MANIFEST, "ok"]
    assert json.loads(before)["objects"]["ok"]["pieces"] == 1
    with pytest.raises(ScenarioError, match="give one of them"):
        import_mesh(tmp_path / "ok.obj", "b", mass=1.0, density=2.0)
