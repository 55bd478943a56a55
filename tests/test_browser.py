"""The report and a Meshcat replay, opened in headless Chromium (marker ``browser``).

Set BINPICK_SCREENSHOTS=folder to keep the screenshots, and BINPICK_REPORT_RUN=RUN_DIR
to report a real run instead of a small synthetic one (the README's report picture is
taken this way).
"""

import os
from pathlib import Path

import pytest

from _browser import Page, not_blank
from _run_folders import write_run
from binpick.cli import main

pytestmark = pytest.mark.browser

MIXED = [["success", "miss", "success", "push", "slip"], ["success", "success", "double_pick"]]


def _keep(name: str, png: bytes) -> None:
    folder = os.environ.get("BINPICK_SCREENSHOTS")
    if folder:
        Path(folder, name).write_bytes(png)


def test_the_report_loads_without_errors_and_shows_its_figures(tmp_path):
    folder = os.environ.get("BINPICK_REPORT_RUN") or write_run(tmp_path / "run", "clear", MIXED)
    report = tmp_path / "report.html"
    assert main(["report", str(folder), "--out", str(report)]) == 0
    with Page(report.resolve().as_uri(), height=1500) as page:
        images = page.evaluate("Array.from(document.images).map(i => i.naturalWidth)")
        assert len(images) >= 8 and min(images) > 50  # every figure decoded
        assert "grasp success" in page.evaluate("document.body.innerText")
        top, whole = page.screenshot(), page.screenshot(full_page=True)
        assert page.errors == []
    assert not_blank(whole)
    _keep("report.png", top)


def test_a_scene_replay_holds_the_bins_and_the_objects(tmp_path):
    replay = tmp_path / "scene.html"
    assert main(["scene", "--objects", "2", "--seed", "1", "--record", str(replay),
                 "--out", str(tmp_path / "scene.yaml")]) == 0
    with Page(replay.resolve().as_uri()) as page:
        names = page.wait_until(
            "(() => { const n = []; viewer.scene.traverse(o => n.push(o.name));"
            " return n.length > 20 ? n : null; })()")
        shot = page.screenshot()
        assert page.errors == []
    names = set(names)
    assert {"bin0", "bin1"} <= names, sorted(names)
    objects = [n for n in names if n.startswith("object0")]
    assert len(objects) == 2, sorted(names)  # object00_<name>, object01_<name>
    assert not_blank(shot)
