"""``binpick grasp``: end to end on a saved scene, with JSON output and an HTML replay."""

import json

import numpy as np
import pytest

from binpick import cli
from binpick.loader import load_scenario
from binpick.models.bins import station_bins
from binpick.models.objects import make_object
from binpick.scene.state import QualityReport, SceneState


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    """Three objects resting on bin 0's floor, saved as a SceneState (no physics needed)."""
    scenario = load_scenario({"seed": 4, "scene": {"objects": {"count": 3}}})
    rng = np.random.default_rng(1)
    objects = [make_object(n, rng) for n in ("foam_brick", "009_gelatin_box", "004_sugar_box")]
    X_WB = station_bins(scenario.scene.bin)[0].X_WB.GetAsMatrix4()
    heights = (0.025, 0.012, 0.0196)  # half of each box's z size: resting on the floor
    X_WO = []
    for i, h in enumerate(heights):
        X = X_WB.copy()
        X[:3, 3] = X_WB[:3, :3] @ np.array([0.0, -0.15 + 0.15 * i, h]) + X_WB[:3, 3]
        X_WO.append(X)
    state = SceneState(scenario, objects, np.array(X_WO), QualityReport(True, True, 0.0))
    return state.save(tmp_path_factory.mktemp("grasp") / "scene.yaml")


def _run(argv):
    return cli.main(argv)


def test_grasp_command_writes_top_k(scene_file, tmp_path, capsys):
    out = tmp_path / "grasps.json"
    rc = _run(["grasp", "--scene", str(scene_file), "--top-k", "4", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "status: ok" in text and "antipodal" in text and "from the cameras" in text
    data = json.loads(out.read_text())
    assert data["status"] == "ok" and 1 <= len(data["top"]) <= 4
    totals = [row["total"] for row in data["top"]]
    assert totals == sorted(totals)
    X = np.array(data["top"][0]["X_WG"])
    np.testing.assert_allclose(X[:3, :3].T @ X[:3, :3], np.eye(3), atol=1e-9)
    # The best hand reaches down into bin 0 (its y axis points mostly down).
    assert X[2, 1] < -0.5


def _cloud_size(text: str) -> int:
    line = next(ln for ln in text.splitlines() if ln.startswith("cloud: "))
    return int(line.split()[1])


def test_grasp_command_on_a_synthetic_cloud(scene_file, tmp_path, capsys):
    # --points sizes the synthetic cloud (sampled on the objects' shapes), and only it.
    sizes = []
    for points in (800, 3000):
        out = tmp_path / f"grasps_{points}.json"
        rc = _run(["grasp", "--scene", str(scene_file), "--cloud", "synthetic",
                   "--points", str(points), "--out", str(out)])
        text = capsys.readouterr().out
        assert rc == 0, text
        assert "synthetic, from the scene's object shapes" in text
        sizes.append(_cloud_size(text))
        data = json.loads(out.read_text())
        assert data["status"] == "ok" and data["top"]
        # The best hand holds one of the three boxes: its centre is near a box top.
        p = np.array(data["top"][0]["X_WG"])[:3, 3]
        assert 0.0 < p[2] < 0.2
    assert 0 < sizes[0] <= 800 < sizes[1] <= 3000


def test_grasp_command_record(scene_file, tmp_path, capsys):
    html = tmp_path / "grasp.html"
    rc = _run(["grasp", "--scene", str(scene_file), "--sampler", "raycast",
               "--record", str(html)])
    assert rc == 0
    assert html.stat().st_size > 10_000 and "meshcat" in html.read_text()[:500]


def test_viewer_draws_cloud_outlines_and_contacts():
    from _grasp_helpers import box_grid_cloud
    from binpick.grasping.scoring import plan_grasp
    from binpick.models.gripper import WSG_50
    from binpick.spec.grasp import GraspConfig
    from binpick.station.meshcat import make_meshcat
    from binpick.viz.grasps import gripper_edges_W, show_result

    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    config = GraspConfig(top_k=3)
    result = plan_grasp(cloud, config, np.random.default_rng(0))
    meshcat = make_meshcat()
    show_result(meshcat, cloud, result, config)
    for path in ("grasp/cloud", "grasp/normals", "grasp/candidates/00", "grasp/candidates/02",
                 "grasp/chosen/gripper", "grasp/chosen/between"):
        assert meshcat.HasPath(f"/drake/{path}"), path
    start, end = gripper_edges_W(np.eye(4), WSG_50, config.opening)
    assert start.shape == end.shape == (3, 36)
    # Every edge is axis-aligned in G and as long as a box side.
    lengths = np.sort(np.unique(np.round(np.linalg.norm(end - start, axis=0), 6)))
    assert 0.146 in lengths and 0.082 in lengths and 0.012 in lengths


def test_grasp_command_bad_input(scene_file, tmp_path, capsys):
    assert _run(["grasp", "--scene", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot be read" in capsys.readouterr().err
    assert _run(["grasp", "--scene", str(scene_file), "--alpha", "-3"]) == 2
    assert "grasp.alpha" in capsys.readouterr().err
