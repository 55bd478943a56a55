"""The runner's safety: one writer per folder, workers that stop with the run, resumes
that notice missing or extra parts and say which setting differs."""

import multiprocessing
import os
import time

import pytest

from _runner_helpers import fake_round, pid_job, row
from binpick.errors import OutputError
from binpick.experiments import dataset
from binpick.experiments.pool import WorkerError, imap_unordered
from binpick.experiments.runner import RunSettings, first_difference, folder_lock, run_rounds


def _settings(rounds=3, **scenario):
    return RunSettings({"parts": 2, **scenario}, rounds, "antipodal", code_version="test")


def test_a_folder_has_one_writer_and_a_dead_holder_leaves_no_stale_lock(tmp_path):
    with folder_lock(tmp_path):
        with pytest.raises(OutputError, match=f"in use by another run \\(pid {os.getpid()}\\)"):
            with folder_lock(tmp_path):
                pass
    # The lock file stays, naming a pid that no longer holds it: the next run goes ahead.
    (tmp_path / ".lock").write_text("999999\n")
    with folder_lock(tmp_path):
        assert (tmp_path / ".lock").read_text().strip() == str(os.getpid())


def test_a_second_run_on_a_locked_folder_is_refused_before_touching_it(tmp_path):
    run_rounds(_settings(), tmp_path, fake_round)
    with folder_lock(tmp_path):
        with pytest.raises(OutputError, match="in use"):
            run_rounds(_settings(), tmp_path, fake_round, resume=True)
    assert len(dataset.attempt_parts(tmp_path)) == 6


def test_pool_returns_every_job_and_re_raises_a_job_error(tmp_path):
    results = dict(imap_unordered(fake_round, {r: ({"parts": 1}, r, tmp_path)
                                               for r in range(4)}, workers=2))
    assert sorted(results) == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="round 1 failed on purpose"):
        run_rounds(_settings(rounds=4, fail_round=1), tmp_path / "b", fake_round, workers=2)
    assert not multiprocessing.active_children()


def test_stopping_the_iteration_kills_the_workers_at_once():
    jobs = {0: (0.0,), 1: (60.0,), 2: (60.0,)}
    t0 = time.perf_counter()
    it = imap_unordered(pid_job, jobs, workers=2)
    key, pid = next(it)
    it.close()  # what an interrupt or an error in the caller does
    assert key == 0 and time.perf_counter() - t0 < 30.0
    assert not multiprocessing.active_children()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_a_worker_killed_from_outside_is_an_error_not_a_hang():
    it = imap_unordered(pid_job, {0: (0.0,), 1: (60.0,)}, workers=2)
    next(it)
    for child in multiprocessing.active_children():
        os.kill(child.pid, 9)
    with pytest.raises(WorkerError, match="died"):
        next(it)


@pytest.mark.parametrize("change", ["delete", "extra"])
def test_resume_notices_a_deleted_or_a_stray_part_of_a_finished_round(tmp_path, change):
    run_rounds(_settings(), tmp_path, fake_round)
    if change == "delete":
        dataset.attempt_parts(tmp_path)[1].unlink()
    else:
        dataset.write_attempt(tmp_path, row(1, 2))
    word = "missing r00000_a001" if change == "delete" else "extra r00001_a002"
    with pytest.raises(dataset.CorruptResultsError, match=word):
        run_rounds(_settings(), tmp_path, fake_round, resume=True)


def test_resume_names_the_setting_that_differs(tmp_path):
    run_rounds(_settings(), tmp_path, fake_round)
    with pytest.raises(OutputError, match=r"scenario\.parts: 2 in the folder, 3 now"):
        run_rounds(RunSettings({"parts": 3}, 3, "antipodal", code_version="test"), tmp_path,
                   fake_round, resume=True)
    assert first_difference({"a": [1, {"b": 2}]}, {"a": [1, {"b": 2}]}) == ""
    assert first_difference({"a": 1}, {"a": 1, "c": 0}) == "c: only in this run"


def test_resume_after_a_killed_round_gives_the_uninterrupted_table(tmp_path):
    full = tmp_path / "full"
    run_rounds(_settings(), full, fake_round)
    cut = tmp_path / "cut"
    run_rounds(_settings(), cut, fake_round)
    (cut / dataset.ROUNDS_DIR / "r00002.json").unlink()  # round 2 was in flight
    (cut / dataset.ATTEMPTS_DIR / ".r00002_a001.parquet.1.tmp").write_text("half")
    run_rounds(_settings(), cut, fake_round, resume=True)
    assert dataset.consolidate(cut).equals(dataset.consolidate(full))
    assert not list((cut / dataset.ATTEMPTS_DIR).glob("*.tmp"))
