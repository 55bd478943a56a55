"""Rounds as Ray tasks, on one machine or a cluster, with no shared filesystem.

Each task runs its round into a scratch folder of its own node, then returns
the round's files (the attempt parts, then the round marker) as bytes; the
driver alone writes them into the results folder, atomically, as the local
pool does, so ``--resume`` works whichever executor made the folder. Workers
get what the run needs through Ray's ``runtime_env``: ``BINPICK_DRAKE_MODELS``
(or, with ``ship_models``, the models folder itself as the task's working
directory) and BLAS/OpenMP thread counts equal to the task's CPU share. A
task whose round raises one of binpick's own errors (a missing models
folder, say) returns it; the driver raises it once, cancels the other tasks,
and the command exits 2 with that one line.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from binpick import errors
from binpick.errors import ModelError, ScenarioError
from binpick.io import atomic_write
from binpick.models.resolve import ENV_VAR as MODELS_VAR

# Set on a worker when the models folder travelled as the task's working directory.
SHIPPED_VAR = "BINPICK_DRAKE_MODELS_SHIPPED"
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
NICENESS_VAR = "RAY_worker_niceness"  # read by a Ray instance when it starts


@dataclass(frozen=True)
class RayOptions:
    """address: the cluster (None: Ray's own discovery, then a local instance);
    cpus_per_task: CPUs each round reserves (and its BLAS/OpenMP threads);
    ship_models: send this machine's models folder with every task."""

    address: str | None = None
    cpus_per_task: float = 1.0
    ship_models: bool = False

    def validate(self) -> RayOptions:
        if not (self.cpus_per_task > 0):
            raise ScenarioError(f"--ray-cpus-per-task {self.cpus_per_task}; expected > 0")
        return self


def runtime_env(options: RayOptions) -> dict:
    """The environment every task starts in."""
    threads = str(max(1, int(options.cpus_per_task)))
    env_vars = {name: threads for name in THREAD_VARS}
    if options.ship_models:
        from binpick.models.resolve import drake_models_folder

        folder = drake_models_folder()
        if folder is None:
            raise ModelError(f"--ray-ship-models needs {MODELS_VAR} set to the models folder "
                             "to send")
        env_vars[SHIPPED_VAR] = "1"
        return {"env_vars": env_vars, "working_dir": str(folder)}
    if os.environ.get(MODELS_VAR):
        env_vars[MODELS_VAR] = os.environ[MODELS_VAR]
    return {"env_vars": env_vars}


def run_remote(round_fn: Callable, scenario: dict, round_index: int) -> dict:
    """On a worker: run the round into a scratch folder and return its files."""
    if os.environ.get(SHIPPED_VAR):
        os.environ[MODELS_VAR] = os.getcwd()  # the shipped folder is the working directory
    with tempfile.TemporaryDirectory(prefix="binpick-round-") as scratch:
        try:
            summary = round_fn(scenario, round_index, Path(scratch))
        except errors.BinPickError as e:
            return {"error": str(e), "kind": type(e).__name__}
        files = {p.relative_to(scratch).as_posix(): p.read_bytes()
                 for p in sorted(Path(scratch).rglob("*")) if p.is_file()}
    return {"summary": summary, "files": files}


def write_round_files(out: Path, files: dict[str, bytes]) -> None:
    """Write a round's files into ``out``: its attempt parts first, its marker last (a
    round counts as finished only once its marker exists)."""
    for name in sorted(files, key=lambda n: n.startswith("rounds/")):
        atomic_write(Path(out) / name, lambda p, data=files[name]: p.write_bytes(data))


def _error(kind: str, message: str) -> errors.BinPickError:
    cls = getattr(errors, kind, errors.BinPickError)
    if not (isinstance(cls, type) and issubclass(cls, errors.BinPickError)):
        cls = errors.BinPickError
    return cls(message)


def ray_map(round_fn: Callable, scenario: dict, todo: list[int], out: Path, workers: int,
            options: RayOptions | None = None) -> Iterator[tuple[int, dict]]:
    """Yield (round, summary) as Ray finishes rounds ``todo``, at most ``workers`` at a
    time, each round's files written into ``out`` before it is yielded."""
    try:  # deferred: Ray is the optional [ray] extra
        import ray
    except ImportError:
        raise ScenarioError("executor='ray' needs the optional extra: pip install "
                            "'binpick[ray]'") from None
    options = (options or RayOptions()).validate()
    if not ray.is_initialized():
        # Ray starts its workers at nice 15, so on a busy machine a round runs many
        # times slower than in the local pool (15x measured); a local instance started
        # here runs them at the driver's priority. Clusters: `RAY_worker_niceness=0 ray start`.
        os.environ.setdefault(NICENESS_VAR, "0")
        try:
            ray.init(address=options.address, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise ScenarioError(f"cannot reach the Ray cluster "
                                f"{options.address or '(auto)'}: {str(e)[:200]}") from None
    remote = ray.remote(run_remote).options(num_cpus=options.cpus_per_task,
                                            runtime_env=runtime_env(options))
    pending: dict = {}
    queue = list(todo)
    try:
        while queue or pending:
            while queue and len(pending) < workers:
                r = queue.pop(0)
                pending[remote.remote(round_fn, scenario, r)] = r
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                r = pending.pop(ref)
                result = ray.get(ref)
                if "error" in result:
                    raise _error(result["kind"], result["error"])
                write_round_files(out, result["files"])
                yield r, result["summary"]
    finally:  # an error, an interrupt or the end: nothing is left running
        for ref in pending:
            ray.cancel(ref, force=True)
