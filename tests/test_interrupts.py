"""Ctrl-C and SIGTERM stop `binpick bench` within seconds, leave no process behind,
and a resume gives the table of an uninterrupted run."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from binpick.experiments import dataset

# A run of tiny rounds: 1 object each, two workers, so rounds are in flight when it stops.
BENCH = ["bench", "--objects", "1", "--rounds", "4", "--workers", "2", "--seed", "5",
         "--sampler", "antipodal"]
TIMING = ["perceive_wall_s", "select_wall_s", "execute_wall_s"]


def _bench(out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "binpick.cli", *BENCH, "--out", str(out),
                           *extra], capture_output=True, text=True, timeout=600)


def _sigint_default() -> None:
    # A shell starts background jobs with SIGINT ignored, and children inherit that: a
    # suite run as `.ci/run &` would hand the bench an ignored Ctrl-C.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        found += [int(c) for c in (task / "children").read_text().split()]
    return found


def _alive(pid: int) -> bool:
    """Running (a zombie waits only for its exit status to be collected)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    done = _bench(out)
    assert done.returncode == 0, done.stderr
    return _rows(out)


def _rows(out: Path) -> str:
    """The table without its wall times, as text (NaN compares equal to NaN)."""
    return json.dumps(dataset.consolidate(out).drop_columns(TIMING).to_pylist())


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux's /proc")
@pytest.mark.parametrize("how, status", [("sigint_group", 130), ("sigterm", 143),
                                         ("sigkill", -9)])
def test_an_interrupted_bench_stops_at_once_and_resumes_to_the_same_table(
        uninterrupted, tmp_path, how, status):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "binpick.cli", *BENCH, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_sigint_default)
    deadline = time.monotonic() + 300
    while not dataset.finished_rounds(out) if (out / dataset.ROUNDS_DIR).exists() else True:
        assert proc.poll() is None and time.monotonic() < deadline, "no round finished"
        time.sleep(0.2)
    children = _children(proc.pid)
    assert children, "the workers were expected to be running"
    t0 = time.monotonic()
    if how == "sigint_group":
        os.killpg(proc.pid, signal.SIGINT)
    else:  # the main process alone: its workers must notice
        proc.send_signal(signal.SIGTERM if how == "sigterm" else signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert time.monotonic() - t0 < 15.0
    assert "Traceback" not in err
    if how != "sigkill":
        assert "--resume" in err
    time.sleep(1.0)
    assert not [c for c in children if _alive(c)], "a worker outlived the run"
    resumed = _bench(out, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert _rows(out) == uninterrupted
