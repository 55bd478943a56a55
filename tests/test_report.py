"""binpick report: the page of one run, two runs compared, and bad input."""

import base64
import re

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from _run_folders import write_run
from binpick.cli import main
from binpick.errors import OutputError
from binpick.experiments import dataset
from binpick.report.page import compare_page, run_page
from binpick.report.runs import NotARunError, load_run

MIXED = [["success", "miss", "success", "push", "slip"], ["success", "success", "double_pick"]]


def _images(page):
    return re.findall(r'src="data:image/png;base64,([^"]+)"', page)


@pytest.mark.parametrize("kind", ["bench", "clear"])
def test_a_run_page_is_self_contained_with_rates_figures_and_a_gallery(tmp_path, kind):
    run = load_run(write_run(tmp_path / kind, kind, MIXED))
    assert run.kind == kind and run.finished and len(run.rows) == 8
    page = run_page(run, failures=10, successes=2)
    assert "<script" not in page and "http" not in page.replace("http-equiv", "")
    assert "grasp success (picks)" in page and "57.1% [25.0, 84.2] (n=7)" in page  # 4 of 7
    assert f"commit {'a' * 12}" in page
    images = _images(page)
    for data in images:
        assert base64.b64decode(data)[:8] == b"\x89PNG\r\n\x1a\n"
    # 5 charts, then 3 failures (miss, slip, double_pick) and 2 of the 4 successes drawn
    assert len(images) == 5 + 3 + 2
    assert page.count('class="card"') == 5 and "scripted slip" in page
    assert "scripted push" not in page  # pushes are not grasp attempts


def test_an_unfinished_run_is_reported_from_the_rows_written_so_far(tmp_path):
    folder = write_run(tmp_path / "run", "bench", MIXED)
    (folder / dataset.ROUNDS_DIR / "r00001.json").unlink()
    run = load_run(folder)
    assert not run.finished and len(run.rows) == 8
    assert "has not finished" in run_page(run)


def test_two_runs_compared_show_the_difference_and_whether_the_intervals_overlap(tmp_path):
    good = load_run(write_run(tmp_path / "good", "bench", [["success"] * 12]))
    bad = load_run(write_run(tmp_path / "bad", "bench", [["miss"] * 12]))
    page = compare_page(good, bad)
    row = re.search(r"<td>grasp success \(picks\)</td>(.*?)</tr>", page).group(1)
    assert "-100.0 points" in row and "<td>no</td>" in row
    close = load_run(write_run(tmp_path / "close", "bench", [["success"] * 11 + ["miss"]]))
    row = re.search(r"<td>grasp success \(picks\)</td>(.*?)</tr>", compare_page(good, close))
    assert "<td>yes</td>" in row.group(1)


def test_the_command_writes_the_report_and_refuses_bad_input(tmp_path, capsys):
    folder = write_run(tmp_path / "run", "clear", MIXED)
    assert main(["report", str(folder)]) == 0
    assert (folder / "report.html").stat().st_size > 10_000
    other = write_run(tmp_path / "other", "clear", MIXED[:1])
    out = tmp_path / "ab.html"
    assert main(["report", str(folder), str(other), "--out", str(out)]) == 0 and out.exists()
    capsys.readouterr()
    cases = [
        (["report", str(tmp_path / "missing")], "is not a folder"),
        (["report", str(tmp_path)], "holds no binpick run"),
        (["report", str(folder), str(other), str(other)], "compares two"),
        (["report", str(folder), "--out", str(folder)], "is a folder"),
        (["report", str(folder), "--replay", "7"], "rounds 0 to 1"),
        (["report", str(write_run(tmp_path / "b", "bench", MIXED)), "--replay", "0",
          "--replay-time", "5"], "--replay-time is for clear runs"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv


def test_a_run_with_no_attempts_or_mixed_schema_versions_is_refused(tmp_path):
    folder = write_run(tmp_path / "run", "bench", MIXED)
    part = dataset.attempt_parts(folder)[0]
    table = pq.read_table(part)
    old = table.replace_schema_metadata({dataset.VERSION_KEY: b"2"})
    pq.write_table(old, part)
    with pytest.raises(dataset.SchemaVersionError, match="mixes attempt-table schema versions"):
        load_run(folder)
    empty = tmp_path / "empty"
    write_run(empty, "bench", [[]])
    with pytest.raises(NotARunError, match="no attempts yet"):
        load_run(empty)
    assert issubclass(NotARunError, OutputError)
    broken = write_run(tmp_path / "broken", "bench", MIXED)
    dataset.attempt_parts(broken)[0].write_bytes(b"not parquet")
    with pytest.raises(dataset.CorruptResultsError, match="corrupt or partial"):
        load_run(broken)
    assert pa is not None
