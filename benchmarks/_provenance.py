"""What code a benchmark ran on: every published row records it (benchmarks only).

``code_version()`` names the git commit of the checkout the benchmark runs from.
When tracked code (src, scenarios, benchmark scripts, pyproject.toml) differs
from that commit, or untracked code exists there, the version says so and
carries a hash of the difference, so that two runs share a version only if
they ran the same code. Publish rows from a clean checkout of a commit, e.g.
``git worktree add --detach /tmp/bench <commit>`` and run the benchmark there.
"""

from __future__ import annotations

import hashlib
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# What decides a benchmark's figures; the results it writes are not code.
CODE_PATHS = ("src", "scenarios", "benchmarks", "pyproject.toml", ":(exclude)benchmarks/results")


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout


def code_version() -> dict:
    """{"commit": full sha, "version": sha12 or "sha12+dirty.<hash8>", "dirty_files": [...],
    "date": UTC time of the call}."""
    commit = _git("rev-parse", "HEAD").strip()
    status = _git("status", "--porcelain", "--untracked-files=all", "--", *CODE_PATHS)
    changed = sorted(line[3:] for line in status.splitlines() if line.strip())
    version = commit[:12]
    if changed:
        digest = hashlib.sha1(_git("diff", "HEAD", "--", *CODE_PATHS).encode())
        for line in status.splitlines():
            if line.startswith("??"):
                path = ROOT / line[3:]
                digest.update(line.encode() + (path.read_bytes() if path.is_file() else b""))
        version += f"+dirty.{digest.hexdigest()[:8]}"
    return {"commit": commit, "version": version, "dirty_files": changed,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def describe(code: dict) -> str:
    """'commit abc123def456, 2026-12-14 10:00 UTC' (with the dirty files named, if any)."""
    text = f"commit {code['version']}, {code['date']}"
    dirty = code["dirty_files"]
    if dirty:
        text += (f" (uncommitted changes to {', '.join(dirty)})" if len(dirty) <= 3 else
                 f" (uncommitted changes to {len(dirty)} files, listed in the JSON)")
    return text


def short_version(code: dict) -> str:
    """The version for a table cell: the commit's first 7 characters, plus "+dirty..."
    when the code differed from it."""
    return code["version"][:7] + code["version"][12:]
