"""Running benchmark rounds in a local process pool, resumably.

The results folder holds ``run.json`` (the settings and the attempt-table
schema version), one Parquet part per
grasp attempt, one marker per finished round, and at the end the consolidated
``attempts.parquet``, ``summary.json`` and ``summary.md``. ``resume=True``
skips finished rounds and redoes unfinished ones (deterministically, so the
final table is the same as an uninterrupted run's). A resume is refused unless
the folder was made with the same settings, the same ``code_version`` and the
same schema version (``dataset.SCHEMA_VERSION``).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path

from binpick.errors import OutputError, ScenarioError
from binpick.experiments import dataset

log = logging.getLogger(__name__)

RUN_FILE = "run.json"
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


def prepare_folder(out: Path, settings: RunSettings, resume: bool) -> dict[int, dict]:
    """Create or check the results folder; returns the rounds already finished."""
    out = Path(out)
    run_file = out / RUN_FILE
    if run_file.exists() and not resume:
        raise OutputError(f"{str(out)!r} already holds a run; pass --resume to continue it, "
                          f"or choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise OutputError(f"results folder {str(out)!r} is not writable: {e.strerror}") from None
    if resume and run_file.exists():
        try:
            saved = json.loads(run_file.read_text())
        except ValueError as e:
            raise dataset.CorruptResultsError(f"{str(run_file)!r} is unreadable: {e}") from None
        if not isinstance(saved, dict):
            raise dataset.CorruptResultsError(f"{str(run_file)!r} holds {type(saved).__name__}; "
                                              "expected the run's settings (a JSON object)")
        found = saved.pop(SCHEMA_VERSION_FIELD, 1)  # run.json records it since version 2
        if found != dataset.SCHEMA_VERSION:
            raise dataset.version_mismatch(f"results folder {str(out)!r}", found)
        saved_code = saved.get("code_version", "")
        if saved_code != settings.code_version:
            raise OutputError(f"{str(out)!r} was made by code version {saved_code!r}, this run "
                              f"is {settings.code_version!r}; a table never mixes code "
                              f"versions: choose another --out")
        if saved != json.loads(json.dumps(asdict(settings))):
            raise OutputError(f"{str(out)!r} was made with different settings than this run; "
                              f"resume with the same arguments or choose another --out")
        dataset.check_results(out)
        finished = dataset.finished_rounds(out)
        removed = dataset.drop_unfinished(out, finished)
        log.info("resuming: %d rounds finished, %d parts of unfinished rounds redone",
                 len(finished), len(removed))
        return finished
    saved = {**asdict(settings), SCHEMA_VERSION_FIELD: dataset.SCHEMA_VERSION}
    run_file.write_text(json.dumps(saved, indent=1))
    return {}


EXECUTORS = ("local", "ray")


def run_rounds(settings: RunSettings, out: Path, round_fn: RoundFn, *, workers: int = 1,
               resume: bool = False, progress: ProgressFn | None = None,
               executor: str = "local") -> list[dict]:
    """Run every round not yet finished; returns all round summaries in order.

    round_fn(scenario_dict, round_index, out) runs one round, writing its attempt
    parts and marker itself, and returns the round summary. It must be a
    module-level function (it is sent to worker processes).
    progress(done, total, summary) is called as each round finishes.
    executor: "local" (a process pool on this machine) or "ray" (the optional
    ``ray`` extra: rounds become Ray tasks on the cluster ``ray.init()`` finds;
    ``out`` must then be a folder every node can write).
    """
    settings.validate()
    if workers <= 0:
        raise ScenarioError(f"workers={workers}; expected a positive number of workers")
    if executor not in EXECUTORS:
        raise ScenarioError(f"executor={executor!r}; expected one of {', '.join(EXECUTORS)}")
    out = Path(out)
    summaries = prepare_folder(out, settings, resume)
    todo = [r for r in range(settings.rounds) if r not in summaries]
    total = settings.rounds
    if progress is not None:
        for s in sorted(summaries):
            progress(len(summaries), total, summaries[s])
    if executor == "ray":
        for r, summary in _ray_map(round_fn, settings.scenario, todo, out, workers):
            summaries[r] = summary
            if progress is not None:
                progress(len(summaries), total, summary)
    elif workers == 1 or len(todo) <= 1:
        for r in todo:
            summaries[r] = round_fn(settings.scenario, r, out)
            if progress is not None:
                progress(len(summaries), total, summaries[r])
    else:
        # spawn, not fork: Drake and its render threads must start fresh in each worker.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pending = {pool.submit(round_fn, settings.scenario, r, out): r for r in todo}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    r = pending.pop(future)
                    summaries[r] = future.result()
                    if progress is not None:
                        progress(len(summaries), total, summaries[r])
    return [summaries[r] for r in range(settings.rounds)]


def _ray_map(round_fn: RoundFn, scenario: dict, todo: list[int], out: Path, workers: int):
    """Yield (round, summary) as Ray finishes them, at most ``workers`` at a time."""
    try:  # deferred: Ray is the optional [ray] extra
        import ray
    except ImportError:
        raise ScenarioError("executor='ray' needs the optional extra: pip install "
                            "'binpick[ray]'") from None
    if not ray.is_initialized():
        ray.init(log_to_driver=False)
    remote = ray.remote(round_fn)
    pending: dict = {}
    queue = list(todo)
    while queue or pending:
        while queue and len(pending) < workers:
            r = queue.pop(0)
            pending[remote.remote(scenario, r, out)] = r
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            yield pending.pop(ref), ray.get(ref)
