"""`binpick perceive` through the real argument parser, on a saved scene."""

import numpy as np
import pytest

import binpick.cli as cli
from binpick.perception.cloud import ProcessedCloud


@pytest.fixture
def main():
    return cli.main


def _scene_file(tmp_path):
    from test_perception_pipeline import _scenario, _state

    return _state(_scenario()).save(tmp_path / "scene.yaml")


def test_perceive_writes_the_processed_cloud(main, tmp_path, capsys):
    scene = _scene_file(tmp_path)
    out = tmp_path / "cloud.npz"
    assert main(["perceive", "--scene", str(scene), "--method", "pca", "--voxel", "0.01",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "bin0_camera2" in text and "status ok" in text and "10 mm voxels" in text
    cloud = ProcessedCloud.load(out)
    assert len(cloud) > 100 and cloud.status == "ok"
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-9)


def test_perceive_rejects_bad_arguments(main, tmp_path, capsys):
    scene = _scene_file(tmp_path)
    assert main(["perceive", "--scene", str(scene), "--voxel", "-1"]) == 2
    assert "perception.voxel_size=-1.0" in capsys.readouterr().err
    assert main(["perceive", "--scene", str(tmp_path / "missing.yaml")]) == 2
    with pytest.raises(SystemExit):
        main(["perceive", "--method", "magic"])


def test_perceive_with_ball_neighbourhoods(main, tmp_path, capsys):
    scene = _scene_file(tmp_path)
    out = tmp_path / "cloud.npz"
    assert main(["perceive", "--scene", str(scene), "--neighbourhood", "ball",
                 "--out", str(out)]) == 0
    assert "status ok" in capsys.readouterr().out
    cloud = ProcessedCloud.load(out)
    assert len(cloud) > 100
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-9)
