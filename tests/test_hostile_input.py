"""Inputs that would use up memory or time are refused early, with a short message."""

import subprocess
import sys
import time

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from binpick.errors import BinPickError, ScenarioError
from binpick.loader import load_scenario
from binpick.yamlfile import MAX_VALUES, check_expansion

LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi")) + "scene: {objects: {count: *i}}\n"


def test_nested_aliases_are_refused_quickly_with_a_short_message():
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError, match="expands to more than") as e:
        load_scenario(LAUGHS)
    assert time.perf_counter() - t0 < 10.0 and len(str(e.value)) < 300


def test_a_wrong_type_names_a_short_form_of_a_big_value():
    with pytest.raises(ScenarioError, match="scene.objects.count") as e:
        load_scenario({"scene": {"objects": {"count": [list(range(1000))] * 1000}}})
    assert len(str(e.value)) < 300


@pytest.mark.parametrize("path, value", [
    ("scene.objects.count", 10**9), ("scene.objects.count", 10**30), ("seed", 10**30),
    ("grasp.antipodal_samples", 10**8), ("grasp.antipodal_rotations", 10**5),
    ("grasp.top_k", 10**6), ("grasp.chunk_size", 10**7), ("grasp.curvature_neighbours", 10**6),
    ("perception.pixel_stride", 1000), ("perception.normals.window", 10**4),
    ("perception.normals.k", 10**6), ("execution.shake_cycles", 10**9),
    ("benchmark.max_pushes", 10**9), ("station.planner.push_min_points", 10**12),
])
def test_a_huge_size_is_refused_before_any_work_naming_the_field(path, value):
    data: dict = {}
    node = data
    *parents, leaf = path.split(".")
    for key in parents:
        node = node.setdefault(key, {})
    node[leaf] = value
    with pytest.raises(ScenarioError, match=path.replace(".", r"\.")):
        load_scenario(data)


def test_a_huge_camera_is_refused():
    with pytest.raises(ScenarioError, match=r"cameras\[0\]\.width"):
        load_scenario({"perception": {"rig": {"cameras": [{"width": 10**20}]}}})


def test_duplicate_keys_and_bad_rpy_tags_are_scenario_errors():
    with pytest.raises(ScenarioError, match="duplicate key 'seed'"):
        load_scenario("seed: 1\nseed: 2\n")
    for text in ("station: {arm: {home: !Rpy 3}}", "scene: {objects: !Rpy {deg: [a, b, c]}}",
                 "scene: {objects: !Rpy {deg: [1, 2]}}"):
        with pytest.raises(ScenarioError, match="Rpy"):
            load_scenario(text)


def test_the_expansion_walk_stops_at_its_budget():
    shared = [0] * 10
    for _ in range(12):
        shared = [shared] * 10  # 10^13 values once expanded, a few hundred bytes in memory
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError):
        check_expansion(shared, "data")
    assert time.perf_counter() - t0 < 5.0
    check_expansion([[0] * 10] * 10, "data", budget=MAX_VALUES)


def test_the_cli_refuses_a_billion_objects_at_once():
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "binpick.cli", "scene", "--objects",
                           "1000000000", "--out", "/dev/null"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and "scene.objects.count" in done.stderr
    assert "Traceback" not in done.stderr and time.perf_counter() - t0 < 30.0


_scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True),
                     st.text(max_size=8))
_keys = st.sampled_from(["seed", "scene", "objects", "count", "set", "grasp", "top_k",
                         "perception", "rig", "cameras", "width", "station", "planner",
                         "kind", "physics", "masses", "bin", "noise", "x"])
_data = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(_keys, inner, max_size=4)), max_leaves=20)


@settings(max_examples=150, deadline=2000, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(_data)
def test_any_generated_scenario_loads_or_is_refused_with_a_binpick_error(data):
    text = yaml.safe_dump(data)
    try:
        load_scenario(text)
    except BinPickError:
        pass


_scene_keys = st.sampled_from(["objects", "X_WO", "name", "kind", "size", "mass", "planar",
                               "quality", "status", "timings", "bin_index", "scenario", "x"])
_scene = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(_scene_keys, inner, max_size=5)),
    max_leaves=25)


@settings(max_examples=150, deadline=2000, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(_scene)
def test_any_generated_scene_file_loads_or_is_refused_with_a_binpick_error(data):
    from binpick.scene.state import SceneState

    try:
        SceneState.from_dict(data)
    except BinPickError:
        pass


@pytest.fixture(scope="module")
def scene_dict():
    from binpick.scene.drop import generate

    state = generate(load_scenario({"seed": 1, "scene": {"objects": {"count": 2,
                                                                      "set": "primitives"}}}))
    return state.to_dict()


def _leaves(data, path=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(data, list) and data:
        for i, v in enumerate(data):
            yield from _leaves(v, path + (i,))
    else:
        yield path


def _with(data, path, value):
    import copy

    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow is a value let through
@settings(max_examples=200, deadline=3000, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.data())
def test_a_scene_file_with_any_one_value_changed_loads_or_is_refused(scene_dict, data):
    from binpick.scene.state import SceneState

    leaves = list(_leaves(scene_dict))
    path = data.draw(st.sampled_from(leaves))
    value = data.draw(st.one_of(_scalars, st.lists(_scalars, max_size=3)))
    try:
        SceneState.from_dict(_with(scene_dict, path, value))
    except BinPickError:
        pass


@pytest.mark.parametrize("change, message", [
    ((0, 0, 0), "X_WO\\[0\\] holds NaN"), ((1, 3, 0), "X_WO\\[1\\] has a bottom row"),
    ((0, 1, 1), "X_WO\\[0\\] has a rotation block"),
])
def test_scene_poses_must_be_rigid_transforms(scene_dict, change, message):
    from binpick.scene.state import SceneState

    i, r, c = change
    value = float("nan") if message.endswith("NaN") else 2.0
    bad = _with(scene_dict, ("X_WO", i, r, c), value)
    with pytest.raises(ScenarioError, match=message):
        SceneState.from_dict(bad)


@pytest.mark.parametrize("field, value, message", [
    ("mass", float("nan"), "objects\\[0\\].mass"), ("mass", -1.0, "objects\\[0\\].mass"),
    ("inertia", [-1.0, 1.0, 1.0, 0.0, 0.0, 0.0], "objects\\[0\\].inertia"),
    ("inertia", [1.0, 1.0, 5.0, 0.0, 0.0, 0.0], "objects\\[0\\].inertia"),
    ("color", [2.0, 0.0, 0.0, 1.0], "objects\\[0\\].color"),
    ("collision", [], "objects\\[0\\].collision"),
    ("hydroelastic_modulus", -5.0, "objects\\[0\\].hydroelastic_modulus"),
    ("p_OCm", [float("inf"), 0.0, 0.0], "objects\\[0\\].p_OCm"),
])
def test_scene_objects_a_simulator_cannot_take_are_refused_naming_the_field(
        scene_dict, field, value, message):
    from binpick.scene.state import SceneState

    with pytest.raises(ScenarioError, match=message):
        SceneState.from_dict(_with(scene_dict, ("objects", 0, field), value))


def test_a_scene_file_reaches_no_mesh_outside_its_folder_unless_allowed(tmp_path):
    import json

    from binpick.scene.drop import generate
    from binpick.scene.state import SceneState

    state = generate(load_scenario({"seed": 1, "scene": {"objects": {
        "count": 1, "names": ["004_sugar_box"]}}}))
    data = state.to_dict()
    assert data["objects"][0]["visual"]["url"].startswith("package://")
    folder = tmp_path / "scenes"
    folder.mkdir()
    (folder / "ok.json").write_text(json.dumps(data))
    SceneState.load(folder / "ok.json")  # package:// is fine
    outside = tmp_path / "secret.gltf"
    outside.write_text("{}")
    inside = folder / "mesh.gltf"
    inside.write_text("{}")
    for target, fine in ((outside, False), (inside, True), (folder / ".." / "secret.gltf", False)):
        data["objects"][0]["visual"]["url"] = f"file://{target}"
        (folder / "s.json").write_text(json.dumps(data))
        if fine:
            SceneState.load(folder / "s.json")
        else:
            with pytest.raises(ScenarioError, match="allow-local-meshes"):
                SceneState.load(folder / "s.json")
            SceneState.load(folder / "s.json", allow_local_meshes=True)
    data["objects"][0]["visual"]["url"] = "https://example.com/x.gltf"
    (folder / "s.json").write_text(json.dumps(data))
    with pytest.raises(ScenarioError, match="visual.url"):
        SceneState.load(folder / "s.json")


def test_fewer_last_resort_pushes_than_ordinary_ones_is_refused():
    with pytest.raises(ScenarioError,
                       match=r"station\.planner\.stuck_pushes=1; expected at least max_pushes"):
        load_scenario({"station": {"planner": {"stuck_pushes": 1}}})
