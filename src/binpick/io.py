"""Output helpers: writes that raise OutputError (never OSError), and early checks."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path

from binpick.errors import OutputError


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` to a temporary file beside ``path``, synced, then renamed onto
    ``path``: a failure part-way (disk full, a kill) leaves the old file whole. The
    temporary name is this writer's own, so two writers never share one. OutputError
    (not OSError) on failure."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write output {str(path)!r}: {e.strerror}") from None
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (``atomic_write``)."""
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def check_not_input(out: str | Path | None, inputs: dict[str, str | Path | None],
                    what: str = "--out") -> None:
    """OutputError if the output ``out`` is one of the command's input files (by
    identity, so another spelling of the same path is caught too)."""
    if out is None or not Path(out).exists():
        return
    for name, path in inputs.items():
        if path is not None and Path(path).exists() and os.path.samefile(out, path):
            raise OutputError(f"{what} {str(out)!r} is the {name} input; writing it would "
                              f"destroy the input: choose another {what}")


def check_writable(path: str | Path | None, what: str = "--out") -> None:
    """Fail before any long work if the file ``path`` cannot be written."""
    if path is None:
        return
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{what} {str(path)!r}: cannot create folder {str(parent)!r}: "
                          f"{e.strerror}") from None
    if target.is_dir():
        raise OutputError(f"{what} {str(path)!r} is a folder; expected a file path")
    if not os.access(parent, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise OutputError(f"{what} {str(path)!r} is not writable")
