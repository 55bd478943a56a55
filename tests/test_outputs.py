"""Outputs never destroy data: no output over an input, writes that fail leave the old
file whole, and every output is checked before the work."""

import errno
import subprocess
import sys

import pytest

from binpick.errors import OutputError
from binpick.io import atomic_write, write_text


def _binpick(*args):
    return subprocess.run([sys.executable, "-m", "binpick.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_a_write_that_fails_part_way_leaves_the_old_file_whole(tmp_path):
    path = write_text(tmp_path / "summary.json", '{"old": true}')

    def disk_full(tmp):
        tmp.write_text('{"new": tr')
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError, match="No space left"):
        atomic_write(path, disk_full)
    assert path.read_text() == '{"old": true}'
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_an_output_over_an_input_is_refused_and_the_input_kept(tmp_path):
    scene = tmp_path / "v.yaml"
    done = _binpick("scene", "--objects", "1", "--seed", "2", "--out", str(scene))
    assert done.returncode == 0, done.stderr
    before = scene.read_bytes()
    for args in (["grasp", "--scene", str(scene), "--out", str(tmp_path / "." / "v.yaml")],
                 ["perceive", "--scene", str(scene), "--record", str(scene)],
                 ["scene", "--scenario", str(scene), "--out", str(scene)]):
        done = _binpick(*args)
        assert done.returncode == 2 and "input" in done.stderr and "Traceback" not in done.stderr
        assert scene.read_bytes() == before


def test_an_unwritable_record_is_refused_before_the_work(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    done = _binpick("scene", "--objects", "1", "--record", str(blocker / "x.html"),
                    "--out", str(tmp_path / "s.yaml"))
    assert done.returncode == 2 and "--record" in done.stderr
    assert not (tmp_path / "s.yaml").exists()
