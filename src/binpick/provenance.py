"""What code made a result: binpick's version and, in a git checkout, its commit.

Recorded in every ``summary.json`` the command line writes, so a report can say
which code produced its figures. (The benchmarks record more: a hash of any
uncommitted change, ``benchmarks/_provenance.py``.)
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from binpick import __version__

SOURCE = Path(__file__).resolve().parent


def code_info() -> dict:
    """{"binpick": version, "commit": sha or "" outside a git checkout, "dirty": whether
    the checkout's source differs from that commit}."""
    info = {"binpick": __version__, "commit": "", "dirty": False}
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=SOURCE, capture_output=True,  # noqa: E731
                                        text=True, timeout=5, check=True).stdout
        info["commit"] = run("rev-parse", "HEAD").strip()
        info["dirty"] = bool(run("status", "--porcelain", "--", str(SOURCE)).strip())
    except (OSError, subprocess.SubprocessError):
        pass  # not a git checkout (an installed wheel), or no git
    return info
