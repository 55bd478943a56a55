"""Output helpers: writes that raise OutputError (never OSError), and early checks."""

from __future__ import annotations

import os
from pathlib import Path

from binpick.errors import OutputError


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path``, raising OutputError (not OSError) on failure."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as e:
        raise OutputError(f"cannot write output {str(path)!r}: {e.strerror}") from None
    return path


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
