"""Commands refuse what they would otherwise ignore, mis-handle or hang on."""

import socket
import subprocess
import sys
import time

import pytest

from binpick.errors import ScenarioError
from binpick.loader import load_scenario


def _binpick(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "binpick.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_yaml_11_exponent_numbers_are_floats():
    s = load_scenario("physics: {time_step: 1e-3}\nscene: {settle: {speed_threshold: 2E-2}}")
    assert s.physics.time_step == 0.001 and s.scene.settle.speed_threshold == 0.02
    with pytest.raises(ScenarioError, match="physics.time_step"):
        load_scenario("physics: {time_step: 1e-3x}")


def test_a_mass_for_an_unknown_object_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("physics: {masses: {no_such_object: 0.2}}\n")
    done = _binpick("scene", "--scenario", str(path), "--out", str(tmp_path / "x.yaml"))
    assert done.returncode == 2 and "physics.masses.no_such_object" in done.stderr


def test_a_draw_refused_before_the_drop_prints_its_error_alone(tmp_path):
    # The progress bar starts with the work: a refused pile shows no empty bar above it.
    done = _binpick("scene", "--objects", "1000", "--out", str(tmp_path / "x.yaml"))
    assert done.returncode == 2 and "exceeds what bin" in done.stderr
    assert "settling" not in done.stderr


def test_equilibrium_takes_no_scenario_it_would_ignore():
    done = _binpick("equilibrium", "--scenario", "clutter_3d")
    assert done.returncode == 2 and "--scenario" in done.stderr


@pytest.mark.parametrize("args, message", [
    (["--meshcat", "--meshcat-host", "no.such.host.invalid"], "does not resolve"),
    (["--meshcat", "--meshcat-port", "99999"], "from 1 to 65535"),
])
def test_meshcat_addresses_that_cannot_work_fail_within_seconds(tmp_path, args, message):
    t0 = time.perf_counter()
    done = _binpick("scene", "--objects", "1", *args, "--out", str(tmp_path / "x.yaml"))
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
    assert time.perf_counter() - t0 < 30.0


def test_a_meshcat_port_in_use_is_refused(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = _binpick("scene", "--objects", "1", "--meshcat", "--meshcat-port", str(port),
                        "--out", str(tmp_path / "x.yaml"))
    assert done.returncode == 2 and "in use" in done.stderr


def test_contact_depth_beyond_the_shapes_is_refused():
    done = _binpick("contact", "--depth", "1")
    assert done.returncode == 2 and "depth" in done.stderr and "Traceback" not in done.stderr


def test_a_scene_that_fails_its_quality_check_has_its_own_exit_status(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("scene: {settle: {timeout: 0.02}}\n")  # no time to come to rest
    out = tmp_path / "x.yaml"
    done = _binpick("scene", "--scenario", str(path), "--objects", "3", "--out", str(out))
    assert done.returncode == 3 and "not_settled" in done.stdout and out.exists()


def test_planar_and_3d_do_not_mix(tmp_path):
    import yaml

    scene3d, planar = tmp_path / "s3.yaml", tmp_path / "sp.yaml"
    assert _binpick("scene", "--objects", "1", "--out", str(scene3d)).returncode == 0
    assert _binpick("scene", "--planar", "--objects", "1", "--out", str(planar)).returncode == 0
    done = _binpick("grasp", "--scene", str(scene3d), "--scenario", "clutter_planar")
    assert done.returncode == 2 and "planar but the scene is 3D" in done.stderr
    data = yaml.safe_load(planar.read_text())
    data["q_planar"] = None
    planar.write_text(yaml.safe_dump(data))
    done = _binpick("grasp", "--scene", str(planar))
    assert done.returncode == 2 and "q_planar" in done.stderr and "Traceback" not in done.stderr
