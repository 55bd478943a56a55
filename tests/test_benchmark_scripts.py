"""Benchmark code the tests rely on, run as the scripts it is (never imported by tests)."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(script: str, *args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args],
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))


def test_batch_scorer_agrees_with_the_sceneGraph_baseline():
    done = _run("baseline_grasp.py", "--check")
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads(done.stdout)
    # Both verdicts occur, and the verdicts, reasons, costs and centred poses match.
    assert 5 < report["finite"] < report["candidates"] - 5
    assert report["same_finite"] and report["same_reason"] and report["agree"]
    assert report["max_total_difference"] <= 1e-9


def test_the_baseline_check_fails_loudly_without_its_flag():
    done = _run("baseline_grasp.py")
    assert done.returncode == 2 and "--check" in done.stderr


def test_every_clutter_run_has_a_valid_scenario():
    done = _run("bench_clutter.py", "--list")
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) >= 12 and any(line.startswith("320x240 cameras, ycb set: 10 objects")
                                    for line in lines)


def test_a_scene_quality_run_started_again_skips_the_scenes_it_has(tmp_path):
    args = ("--sets", "primitives", "--counts", "2", "--seeds", "2", "--workers", "1",
            "--out", str(tmp_path), "--runs-dir", str(tmp_path / "runs"))
    first = _run("bench_scene_quality.py", *args, timeout=300)
    assert first.returncode == 0, first.stdout + first.stderr
    (log,) = (tmp_path / "runs").glob("*/scene_quality.jsonl")
    with log.open("a") as f:
        f.write('{"key": ["primitives", 2, ')  # a line cut short by a kill
    rows = json.loads((tmp_path / "scene_quality.json").read_text())["rows"]
    again = _run("bench_scene_quality.py", *args, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "2 scenes done, 0 to go" in again.stdout
    redone = json.loads((tmp_path / "scene_quality.json").read_text())
    assert redone["rows"] == rows and redone["resumed_scenes"] == 2
    other = _run("bench_scene_quality.py", *args[:3], "1", *args[4:], timeout=300)
    assert other.returncode == 0, other.stdout + other.stderr
    kept = json.loads((tmp_path / "scene_quality.json").read_text())["rows"]
    assert [(r["objects"], r["commit"]) for r in kept] == [(1, rows[0]["commit"]),
                                                          (2, rows[0]["commit"])]
    assert kept[1] == rows[0]  # the 2-object row, kept as it was
