"""A local process pool for benchmark rounds that stops when it is told to.

``concurrent.futures.ProcessPoolExecutor`` lets queued rounds run on after a
Ctrl-C, can deadlock on a second one, and leaves its workers running when the
main process is killed. Here the workers ignore SIGINT (the main process
decides), die with their parent (Linux's parent-death signal, and a watchdog on
the parent's pid elsewhere), and are terminated the moment the caller stops
iterating, for whatever reason: an interrupt, an error, or the end.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator

# s: how often a worker checks that its parent lives, and the main process that its
# workers do.
WATCH_PERIOD = 0.5
_PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)


class WorkerError(RuntimeError):
    """A worker died without reporting (killed, out of memory), or raised an exception
    that cannot be sent back (its text is kept)."""


def _die_with_parent(parent_pid: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass

    def watch() -> None:  # the portable fallback, and the case of a parent already gone
        while os.getppid() == parent_pid:
            time.sleep(WATCH_PERIOD)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _worker(fn: Callable, tasks, results, parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    for key, args in iter(tasks.get, None):
        try:
            message = (key, True, fn(*args))
        except BaseException as e:  # sent back whole; the main process re-raises it
            message = (key, False, e)
        try:
            payload = pickle.dumps(message)
        except Exception:
            text = "".join(traceback.format_exception(message[2]))[-2000:]
            payload = pickle.dumps((key, False, WorkerError(text)))
        results.put(payload)


def imap_unordered(fn: Callable, jobs: dict, workers: int) -> Iterator[tuple[object, object]]:
    """Yield (key, fn(*args)) for each ``key: args`` of ``jobs`` as workers finish them.

    fn must be a module-level function. A job's exception is re-raised here (the
    other workers are then stopped). Stopping the iteration early (an interrupt, an
    exception, ``close()``) terminates every worker at once; the jobs in flight are
    lost, so they must be safe to redo.
    """
    # spawn, not fork: Drake and its render threads must start fresh in each worker.
    context = multiprocessing.get_context("spawn")
    tasks, results = context.Queue(), context.Queue()
    for key, args in jobs.items():
        tasks.put((key, args))
    n = min(workers, len(jobs))
    for _ in range(n):
        tasks.put(None)
    procs = [context.Process(target=_worker, args=(fn, tasks, results, os.getpid()),
                             daemon=True, name=f"binpick-worker-{i}") for i in range(n)]
    try:
        for p in procs:
            p.start()
        for _ in range(len(jobs)):
            while True:
                try:
                    key, ok, value = pickle.loads(results.get(timeout=WATCH_PERIOD))
                    break
                except queue.Empty:
                    dead = [p for p in procs if p.exitcode not in (None, 0)]
                    if dead:
                        raise WorkerError(f"worker {dead[0].name} died (exit code "
                                          f"{dead[0].exitcode}) without reporting") from None
            if not ok:
                raise value
            yield key, value
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
        for p in procs:
            p.join(timeout=5.0)
        for q in (tasks, results):
            q.cancel_join_thread()
            q.close()
