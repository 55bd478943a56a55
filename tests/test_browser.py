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


# Names of the object groups whose meshes have loaded (glTF loads after the page does).
LOADED_OBJECTS = ("(() => { const done = new Set(); viewer.scene.traverse(o => {"
                  " if (o.type !== 'Mesh') return; let q = o.parent;"
                  " while (q && !q.name.startsWith('object0')) q = q.parent;"
                  " if (q) done.add(q.name); }); return Array.from(done); })()")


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


def test_a_grasp_replay_is_framed_on_the_bin_with_objects_layers_and_a_legend(tmp_path):
    scene = tmp_path / "scene.yaml"
    assert main(["scene", "--objects", "3", "--seed", "2", "--out", str(scene)]) == 0
    replay = tmp_path / "grasp.html"
    assert main(["grasp", "--scene", str(scene), "--top-k", "4", "--record", str(replay)]) in (0, 1)
    with Page(replay.resolve().as_uri()) as page:
        names = set(page.wait_until(
            "(() => { const n = []; viewer.scene.traverse(o => n.push(o.name));"
            " return n.includes('chosen') ? n : null; })()"))
        page.wait_until(f"{LOADED_OBJECTS}.length === 3 || null")
        camera = page.evaluate("viewer.camera.position.toArray()")
        legend = page.evaluate("document.getElementById('binpick-legend').innerText")
        shot = page.screenshot()
        assert page.errors == []
    assert {"cloud", "normals", "candidates", "chosen", "bin0"} <= names, sorted(names)
    assert len([n for n in names if n.startswith("object0")]) == 3
    assert "candidates" in legend and "lower is better" in legend
    # Framed on bin 0 (at the world origin), not on the distant default view.
    assert 0.3 < sum(c * c for c in camera) ** 0.5 < 1.5, camera
    assert not_blank(shot)
    _keep("grasp_replay.png", shot)


def test_a_bench_round_replays_attempt_by_attempt_from_the_report(tmp_path):
    run = tmp_path / "run"
    assert main(["bench", "--rounds", "1", "--objects", "2", "--seed", "4", "--workers", "1",
                 "--sampler", "antipodal", "--out", str(run)]) == 0
    report = tmp_path / "report.html"
    assert main(["report", str(run), "--out", str(report), "--replay", "0"]) == 0
    with Page(report.resolve().as_uri()) as page:
        links = page.evaluate("Array.from(document.querySelectorAll('ul a'))"
                              ".map(a => [a.textContent, a.href])")
        assert page.errors == []
    assert links and all("differs" not in text for text, _ in links), links
    with Page(links[0][1]) as page:
        names = set(page.wait_until(
            "(() => { const n = []; viewer.scene.traverse(o => n.push(o.name));"
            " return n.some(x => x.startsWith('object0')) ? n : null; })()"))
        assert page.errors == []
    assert {"bin0", "bin1"} <= names and any("wsg" in n.lower() for n in names), sorted(names)
