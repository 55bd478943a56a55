"""Running benchmark rounds in a local process pool, resumably.

The results folder holds ``run.json`` (the settings and the attempt-table
schema version), one Parquet part per
grasp attempt, one marker per finished round, and at the end the consolidated
``attempts.parquet``, ``summary.json`` and ``summary.md``. ``resume=True``
skips finished rounds and redoes unfinished ones (deterministically, so the
final table is the same as an uninterrupted run's). A resume is refused unless
the folder was made with the same settings, the same ``code_version`` and the
same schema version (``dataset.SCHEMA_VERSION``), and unless every finished
round still has exactly the attempt parts it wrote. One run at a time writes a
folder (``folder_lock``). Local workers stop the moment the run does
(``experiments.pool``): an interrupted run loses only its rounds in flight,
which a resume redoes.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from binpick.errors import OutputError, ScenarioError
from binpick.experiments import dataset
from binpick.experiments.pool import imap_unordered
from binpick.experiments.ray_executor import RayOptions, ray_map
from binpick.io import write_text
from binpick.spec.checks import short

log = logging.getLogger(__name__)

RUN_FILE = "run.json"
LOCK_FILE = ".lock"  # holds the pid of the run writing the folder
SCHEMA_VERSION_FIELD = "schema_version"  # in run.json, beside the settings

RoundFn = Callable[[dict, int, Path], dict]
ProgressFn = Callable[[int, int, dict], None]


@dataclass(frozen=True)
class RunSettings:
    """What a results folder was made with; a resume must match it exactly.

    scenario: the scenario as plain data (see config.to_dict).
    rounds: how many rounds; sampler: the grasp sampler's name.
    code_version: what code made the rows (e.g. a git commit); "" when the caller does
        not track it. A resume must run the same code, so that no table mixes versions.
    """

    scenario: dict
    rounds: int
    sampler: str
    code_version: str = ""

    def validate(self) -> None:
        if self.rounds <= 0:
            raise ScenarioError(f"rounds={self.rounds}; expected a positive number of rounds")


def read_run_file(folder: Path) -> dict:
    """The settings in ``folder``'s run.json; CorruptResultsError naming the file when it
    cannot be read or holds no JSON object."""
    run_file = Path(folder) / RUN_FILE
    try:
        saved = json.loads(run_file.read_text())
    except (ValueError, OSError) as e:
        raise dataset.CorruptResultsError(f"{str(run_file)!r} is unreadable: {e}") from None
    if not isinstance(saved, dict):
        raise dataset.CorruptResultsError(f"{str(run_file)!r} holds {type(saved).__name__}; "
                                          "expected the run's settings (a JSON object)")
    return saved


def prepare_folder(out: Path, settings: RunSettings, resume: bool) -> dict[int, dict]:
    """Create or check the results folder; returns the rounds already finished."""
    out = Path(out)
    run_file = out / RUN_FILE
    if run_file.exists() and not resume:
        raise OutputError(f"{str(out)!r} already holds a run; pass --resume to continue it, "
                          f"or choose another --out")
    if resume and run_file.exists():
        saved = read_run_file(out)
        found = saved.pop(SCHEMA_VERSION_FIELD, 1)  # run.json records it since version 2
        if found != dataset.SCHEMA_VERSION:
            raise dataset.version_mismatch(f"results folder {str(out)!r}", found)
        saved_code = saved.get("code_version", "")
        if saved_code != settings.code_version:
            raise OutputError(f"{str(out)!r} was made by code version {saved_code!r}, this run "
                              f"is {settings.code_version!r}; a table never mixes code "
                              f"versions: choose another --out")
        differs = first_difference(saved, json.loads(json.dumps(asdict(settings))))
        if differs:
            raise OutputError(f"{str(out)!r} was made with different settings than this run "
                              f"({differs}); resume with the same arguments or choose another "
                              f"--out")
        dataset.check_results(out)
        finished = dataset.finished_rounds(out)
        removed = dataset.drop_unfinished(out, finished)
        log.info("resuming: %d rounds finished, %d parts of unfinished rounds redone",
                 len(finished), len(removed))
        return finished
    saved = {**asdict(settings), SCHEMA_VERSION_FIELD: dataset.SCHEMA_VERSION}
    write_text(run_file, json.dumps(saved, indent=1))
    return {}


def first_difference(saved, now, path: str = "") -> str:
    """The first setting where ``saved`` and ``now`` differ, in words ("" if none)."""
    if isinstance(saved, dict) and isinstance(now, dict):
        for key in sorted(set(saved) | set(now), key=str):
            where = f"{path}.{key}" if path else str(key)
            if key not in saved or key not in now:
                return f"{where}: only in {'this run' if key in now else 'the folder'}"
            found = first_difference(saved[key], now[key], where)
            if found:
                return found
        return ""
    if isinstance(saved, list) and isinstance(now, list) and len(saved) == len(now):
        for i, (a, b) in enumerate(zip(saved, now)):
            found = first_difference(a, b, f"{path}[{i}]")
            if found:
                return found
        return ""
    if saved != now:
        return f"{path or 'settings'}: {short(saved)} in the folder, {short(now)} now"
    return ""


@contextmanager
def folder_lock(out: Path):
    """Hold the results folder's lock file for a run: one writer per folder. The lock is
    the kernel's (flock), so it goes with its holder however that ends: no stale locks."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        handle = open(out / LOCK_FILE, "a+")
    except OSError as e:
        raise OutputError(f"results folder {str(out)!r} is not writable: {e.strerror}") from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            raise OutputError(f"{str(out)!r} is in use by another run (pid {holder}); wait "
                              f"for it to end, stop it, or choose another --out") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield
    finally:
        handle.close()  # releases the lock; the file stays (removing it would race)


EXECUTORS = ("local", "ray")


def run_rounds(settings: RunSettings, out: Path, round_fn: RoundFn, *, workers: int = 1,
               resume: bool = False, progress: ProgressFn | None = None,
               executor: str = "local", ray: RayOptions | None = None) -> list[dict]:
    """Run every round not yet finished; returns all round summaries in order.

    round_fn(scenario_dict, round_index, out) runs one round, writing its attempt
    parts and marker itself, and returns the round summary. It must be a
    module-level function (it is sent to worker processes).
    progress(done, total, summary) is called as each round finishes.
    executor: "local" (a process pool on this machine) or "ray" (the optional
    ``ray`` extra: rounds become Ray tasks, ``experiments.ray_executor``; their files
    come back through Ray, so only this process writes ``out``). ray: the cluster's
    address, CPUs per task, whether to ship the models folder.
    """
    settings.validate()
    if workers <= 0:
        raise ScenarioError(f"workers={workers}; expected a positive number of workers")
    if executor not in EXECUTORS:
        raise ScenarioError(f"executor={executor!r}; expected one of {', '.join(EXECUTORS)}")
    out = Path(out)
    with folder_lock(out):
        return _run_unlocked(settings, out, round_fn, workers, resume, progress, executor, ray)


def _run_unlocked(settings: RunSettings, out: Path, round_fn: RoundFn, workers: int,
                  resume: bool, progress: ProgressFn | None, executor: str,
                  ray: RayOptions | None) -> list[dict]:
    summaries = prepare_folder(out, settings, resume)
    todo = [r for r in range(settings.rounds) if r not in summaries]
    total = settings.rounds
    if progress is not None:
        for s in sorted(summaries):
            progress(len(summaries), total, summaries[s])
    if executor == "ray":
        for r, summary in ray_map(round_fn, settings.scenario, todo, out, workers, ray):
            summaries[r] = summary
            if progress is not None:
                progress(len(summaries), total, summary)
    elif workers == 1 or len(todo) <= 1:
        for r in todo:
            summaries[r] = round_fn(settings.scenario, r, out)
            if progress is not None:
                progress(len(summaries), total, summaries[r])
    else:
        jobs = {r: (settings.scenario, r, out) for r in todo}
        for r, summary in imap_unordered(round_fn, jobs, workers):
            summaries[r] = summary
            if progress is not None:
                progress(len(summaries), total, summary)
    return [summaries[r] for r in range(settings.rounds)]
