"""The pipeline end to end on VTK renders of a hand-placed scene, plus empty and bad input."""

import dataclasses
import logging

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.loader import load_scenario
from binpick.models.bins import station_bins
from binpick.models.objects import ObjectSpec, Shape, solid_inertia
from binpick.perception.cloud import CloudStatus, ProcessedCloud
from binpick.perception.noise import add_depth_noise
from binpick.perception.pipeline import bin_crop_box, perceive, process_images
from binpick.perception.render import build_rendered_scene, render_scene
from binpick.perception.synthetic import intrinsics_for
from binpick.scene.state import QualityReport, SceneState
from binpick.spec.perception import NoiseSpec
from binpick.station.cameras import CameraImage

RADIUS = 0.05


def _object(name, shape):
    return ObjectSpec(name=name, mass=0.2, inertia=solid_inertia(shape, 0.2), collision=(shape,))


def _scenario(method="depth_image", **perception):
    cams = [{"p_BC": list(c.p_BC), "width": 320, "height": 240}
            for c in load_scenario({}).perception.rig.cameras]
    return load_scenario({"seed": 5, "perception": {"rig": {"cameras": cams, "bins": [0]},
                                                    "normals": {"method": method},
                                                    **perception}})


def _state(scenario):
    """A sphere and a box resting on bin 0's floor (no physics needed to render)."""
    bin0 = station_bins(scenario.scene.bin)[0]
    objects = [_object("sphere", Shape("sphere", (RADIUS,))),
               _object("box", Shape("box", (0.06, 0.1, 0.04)))]
    X_WO = np.tile(np.eye(4), (2, 1, 1))
    X_WO[0, :3, 3] = bin0.X_WB.multiply(np.array([0.05, -0.08, RADIUS]))
    X_WO[1, :3, 3] = bin0.X_WB.multiply(np.array([-0.06, 0.1, 0.02]))
    return SceneState(scenario, objects, X_WO, QualityReport(True, True, 0.0))


@pytest.fixture(scope="module")
def rendered():
    scenario = _scenario()
    state = _state(scenario)
    return state, build_rendered_scene(state)


def test_rig_adds_camera_bodies_and_renders_headless(rendered):
    state, scene = rendered
    for i in range(3):
        assert scene.plant.HasBodyNamed(f"bin0_camera{i}")
    images = scene.capture(0)
    assert len(images) == 3
    for image in images:
        assert image.depth.shape == (240, 320)
        seen = np.isfinite(image.depth) & (image.depth > 0)
        assert seen.mean() > 0.5  # looking into the bin, not at the sky
        np.testing.assert_allclose(image.X_WC[:3, :3].T @ image.X_WC[:3, :3], np.eye(3),
                                   atol=1e-12)


def test_pipeline_cloud_is_cropped_oriented_and_sees_the_sphere(rendered):
    state, scene = rendered
    result = perceive(state, rendered=scene)
    cloud = result.cloud
    assert result.status == "ok" and len(cloud) > 1000
    lo, hi = bin_crop_box(state.scenario, 0)
    assert np.all((cloud.xyz >= lo - 1e-9) & (cloud.xyz <= hi + 1e-9))
    assert set(np.unique(cloud.camera)) == {0, 1, 2}
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-9)
    # Every per-camera normal faces the camera that saw it.
    for stage in result.cameras:
        to_cam = stage.X_WC[:3, 3] - stage.cloud.xyz
        assert np.all(np.einsum("ij,ij->i", stage.cloud.normals, to_cam) > 0)
        assert len(stage.cropped) <= len(stage.raw)
    # Sphere points: outward normals close to analytic (VTK tessellates the sphere).
    c = state.X_WO[0, :3, 3]
    r = np.linalg.norm(cloud.xyz - c, axis=1)
    on_sphere = np.abs(r - RADIUS) < 0.002
    assert on_sphere.sum() > 100
    outward = (cloud.xyz[on_sphere] - c) / r[on_sphere, None]
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", cloud.normals[on_sphere],
                                                   outward), -1, 1)))
    assert np.median(angle) < 3.0
    assert result.merged.curvature.min() >= 0
    assert set(result.timings_ms) >= {"back_project", "crop", "normals", "merge",
                                      "downsample"}


def test_pca_and_depth_image_methods_give_similar_clouds(rendered):
    state, _ = rendered
    keep_floor = {"floor_margin": 0.0}  # the floor is the flat reference here
    a = perceive(state, scenario=_scenario(crop=keep_floor)).cloud
    b = perceive(state, scenario=_scenario("pca", crop=keep_floor)).cloud
    assert abs(len(a) - len(b)) <= 0.02 * len(a)
    up = np.array([0.0, 0.0, 1.0])
    floor_a = a.xyz[:, 2] < 0.003
    floor_b = b.xyz[:, 2] < 0.003
    assert np.median(a.normals[floor_a] @ up) > 0.999 and np.median(b.normals[floor_b] @ up) > 0.999


def test_same_seed_gives_the_same_cloud():
    scenario = _scenario(noise={"enabled": True})
    state = _state(scenario)
    a = perceive(state).cloud
    b = perceive(state).cloud
    np.testing.assert_array_equal(a.xyz, b.xyz)
    np.testing.assert_array_equal(a.normals, b.normals)
    c = perceive(state, scenario=dataclasses.replace(scenario, seed=6)).cloud
    assert len(c) != len(a) or not np.array_equal(c.xyz, a.xyz)


def test_render_scene_returns_depth_pose_and_intrinsics(rendered):
    state, _ = rendered
    images = render_scene(state)
    assert [im.name for im in images] == ["bin0_camera0", "bin0_camera1", "bin0_camera2"]
    k = images[0].intrinsics
    assert (k.width, k.height) == (320, 240)
    assert k.fy == pytest.approx(120 / np.tan(np.pi / 8))


def test_camera_that_sees_nothing_gives_an_empty_cloud_and_a_warning(caplog):
    scenario = _scenario()
    image = CameraImage(np.full((24, 32), np.inf, np.float32), np.eye(4), intrinsics_for(32, 24),
                        "blind", 0, (0.1, 3.0))
    with caplog.at_level(logging.WARNING, logger="binpick.perception.pipeline"):
        result = process_images([image], scenario.perception, bin_crop_box(scenario, 0))
    assert result.cloud.empty and result.status is CloudStatus.NO_DEPTH
    assert result.merged.status is CloudStatus.NO_DEPTH
    assert result.cameras[0].nonfinite == 24 * 32
    assert "sees nothing" in caplog.text


def test_empty_crop_is_a_status_not_an_exception(rendered, caplog):
    state, scene = rendered
    images = scene.capture(0)
    far = (np.array([10.0, 10.0, 10.0]), np.array([11.0, 11.0, 11.0]))
    with caplog.at_level(logging.WARNING, logger="binpick.perception.pipeline"):
        result = process_images(images, state.scenario.perception, far)
    assert result.cloud.empty and result.status is CloudStatus.EMPTY_CROP
    assert "no points inside the crop box" in caplog.text


def test_statuses_are_saved_as_their_values(tmp_path):
    path = ProcessedCloud.empty_cloud(CloudStatus.NO_DEPTH).save(tmp_path / "blind.npz")
    with np.load(path) as data:
        assert str(data["status"]) == "no_depth" and data["status"].dtype.kind == "U"
    assert ProcessedCloud.load(path).status is CloudStatus.NO_DEPTH
    # Clouds saved before "no depth" had its own name still load.
    np.savez(tmp_path / "old.npz", xyz=np.zeros((0, 3)), normals=np.zeros((0, 3)),
             curvature=np.zeros(0), camera=np.zeros(0, int), status=np.array("no_points"))
    assert ProcessedCloud.load(tmp_path / "old.npz").status is CloudStatus.NO_DEPTH
    np.savez(tmp_path / "bad.npz", xyz=np.zeros((0, 3)), normals=np.zeros((0, 3)),
             curvature=np.zeros(0), camera=np.zeros(0, int), status=np.array("gone"))
    with pytest.raises(ScenarioError, match="bad.npz.*'gone'; expected one of ok, no_depth"):
        ProcessedCloud.load(tmp_path / "bad.npz")


def test_noise_grows_with_range_and_is_seeded():
    depth = np.concatenate([np.full(20000, 0.5), np.full(20000, 2.0), [np.inf]]).astype(np.float32)
    spec = NoiseSpec(enabled=True, sigma_base=0.001, sigma_scale=0.002, dropout=0.1)
    a = add_depth_noise(depth, spec, np.random.default_rng(1))
    b = add_depth_noise(depth, spec, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    near, far = a[:20000], a[20000:40000]
    sd_near = np.std(near[np.isfinite(near)] - 0.5)
    sd_far = np.std(far[np.isfinite(far)] - 2.0)
    assert sd_near == pytest.approx(0.001 + 0.002 * 0.25, rel=0.1)
    assert sd_far == pytest.approx(0.001 + 0.002 * 4.0, rel=0.1)
    assert np.mean(~np.isfinite(a[:40000])) == pytest.approx(0.1, abs=0.01)
    assert np.isinf(a[-1])
    off = add_depth_noise(depth, NoiseSpec(), np.random.default_rng(1))
    np.testing.assert_array_equal(off, depth)


def test_planar_scene_poses_come_from_q_planar():
    scenario = _scenario()
    scenario = dataclasses.replace(
        scenario, scene=dataclasses.replace(scenario.scene, planar=True)).validate()
    bin0 = station_bins(scenario.scene.bin)[0]
    objects = [_object("sphere", Shape("sphere", (RADIUS,)))]
    # PlanarJoint (x, z, theta) in the bin's xz plane: the sphere rests at x = 0.06 in B.
    state = SceneState(scenario, objects, np.eye(4)[None], QualityReport(True, True, 0.0),
                       q_planar=np.array([[0.06, RADIUS, 0.0]]))
    cloud = perceive(state).cloud
    c = bin0.X_WB.multiply(np.array([0.06, 0.0, RADIUS]))
    on_sphere = np.abs(np.linalg.norm(cloud.xyz - c, axis=1) - RADIUS) < 0.002
    assert on_sphere.sum() > 50
