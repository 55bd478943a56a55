"""The binpick command: success, and clean errors with no traceback."""

import subprocess
import sys

import pytest

from binpick.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "binpick.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_scene_command_writes_scene(tmp_path):
    out = tmp_path / "scene.yaml"
    assert main(["scene", "--objects", "2", "--set", "sphere", "--seed", "1",
                 "--out", str(out)]) == 0
    from binpick.scene.state import SceneState

    state = SceneState.load(out)
    assert len(state) == 2 and state.seed == 1
    assert main(["scene", "--objects", "2", "--set", "sphere", "--seed", "1", "--sleep",
                 "--out", str(out)]) == 0
    slept = SceneState.load(out)
    assert slept.scenario.scene.settle.sleep and slept.quality.passed


@pytest.mark.parametrize("args, message", [
    (["scene", "--set", "teapots"], "teapots"),
    (["scene", "--objects", "500", "--set", "ycb"], "can hold"),
    (["scene", "--scenario", "nope.yaml"], "not found|cannot be read"),
    (["scene", "--out", "/proc/forbidden/scene.yaml"], "--out"),
    (["scene", "--planar", "--sleep"], "sleep"),
])
def test_bad_input_exits_nonzero_without_traceback(args, message):
    result = run(*args)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    import re

    assert re.search(message, result.stderr), result.stderr


def test_argparse_rejects_nonpositive_counts():
    result = run("scene", "--objects", "0")
    assert result.returncode == 2 and "from 1 to" in result.stderr
