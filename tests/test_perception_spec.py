"""Perception scenario schema: defaults, strict loading, and bad camera specs."""

import math

import numpy as np
import pytest
import yaml

from binpick.errors import ScenarioError
from binpick.loader import dump_scenario, load_scenario, replace_path
from binpick.spec.perception import CameraSpec
from binpick.station.cameras import check_rig_clear_of_bins


def _with_camera(**camera):
    return {"perception": {"rig": {"cameras": [camera]}}}


def test_defaults_three_cameras_per_bin_and_round_trip():
    s = load_scenario({})
    cams = s.perception.rig.cameras
    assert len(cams) == 3 and s.perception.rig.bins == (0, 1)
    assert all((c.width, c.height) == (640, 480) and c.fov_y == pytest.approx(math.pi / 4)
               for c in cams)
    assert load_scenario(yaml.safe_load(dump_scenario(s))) == s


def test_look_at_pose_points_z_at_target_with_y_down():
    cam = CameraSpec(p_BC=(0.0, 0.45, 0.55), target_B=(0.0, 0.0, 0.05))
    X = cam.X_BC()
    R = X[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    to_target = np.subtract(cam.target_B, cam.p_BC)
    np.testing.assert_allclose(R[:, 2], to_target / np.linalg.norm(to_target), atol=1e-12)
    assert R[2, 1] < 0  # image "down" points down in the world
    # Straight down is handled too.
    R2 = CameraSpec(p_BC=(0, 0, 1), target_B=(0, 0, 0)).X_BC()[:3, :3]
    np.testing.assert_allclose(R2[:, 2], [0, 0, -1], atol=1e-12)


@pytest.mark.parametrize("camera, field", [
    ({"width": 0}, "width"),
    ({"height": -3}, "height"),
    ({"width": 10**20}, "width"),
    ({"fov_y": 0.0}, "fov_y"),
    ({"fov_y": 3.2}, "fov_y"),
    ({"target_B": [0.0, 0.45, 0.55], "p_BC": [0.0, 0.45, 0.55]}, "target_B"),
])
def test_bad_camera_names_the_field(camera, field):
    with pytest.raises(ScenarioError, match=rf"perception\.rig\.cameras\[0\].*{field}"):
        load_scenario(_with_camera(**camera))


def test_camera_inside_a_wall_is_rejected():
    # Bin frame B: the +x wall's centre is at x = inner/2 + thickness/2, z = height/2.
    # A model check (it needs the bins' geometry), made wherever cameras are built.
    scenario = load_scenario(_with_camera(p_BC=[0.22, 0.0, 0.1]))
    with pytest.raises(ScenarioError, match=r"perception\.rig\.cameras\[0\]\.p_BC.*wall_px"):
        check_rig_clear_of_bins(scenario)


def test_other_bad_perception_values():
    for data, field in [
        ({"voxel_size": 0.0}, "perception.voxel_size"),
        ({"pixel_stride": 0}, "perception.pixel_stride"),
        ({"rig": {"cameras": []}}, "perception.rig.cameras"),
        ({"rig": {"bins": [2]}}, "perception.rig.bins"),
        ({"rig": {"depth_range": [0.5, 0.2]}}, "perception.rig.depth_range"),
        ({"normals": {"method": "magic"}}, "perception.normals.method"),
        ({"normals": {"k": 2}}, "perception.normals.k"),
        ({"normals": {"neighbourhood": "sphere"}}, "perception.normals.neighbourhood"),
        ({"normals": {"ball_radius": 0.0}}, "perception.normals.ball_radius"),
        ({"noise": {"dropout": 1.5}}, "perception.noise.dropout"),
        ({"crop": {"bogus": 1}}, "perception.crop.bogus"),
    ]:
        with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
            load_scenario({"perception": data})


def test_a_path_can_set_a_field_of_every_camera():
    s = replace_path(load_scenario("clutter_bench"), "perception.rig.cameras[*].width", 320)
    cams = s.perception.rig.cameras
    assert len(cams) == 3 and all(c.width == 320 and c.height == 480 for c in cams)
    assert [c.p_BC for c in cams] == [c.p_BC for c in load_scenario("clutter_bench")
                                      .perception.rig.cameras]
