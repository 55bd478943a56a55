"""The grasp-attempt table: its Parquet schema, crash-safe writing and reading.

Every attempt is written as its own small Parquet file the moment it ends
(written to a temporary name, then renamed, so a killed run never leaves a
half-written part). A round's marker file is written when the round ends.
``consolidate`` joins the parts into one ``attempts.parquet``.

Columns (one row per grasp attempt):
- scene_seed (int64), round (int32), attempt (int32), sampler (string),
  objects_before (int32): objects in the bin before the attempt.
- X_WG: 16 float64, the row-major 4x4 grasp pose in W (metres).
- cost (float64) and cost_terms (map string -> float64): the planner's score.
- outcome (string: success, double_pick, miss, slip, collision_abort, blew_up,
  planner_error; clearing runs add no_path; a push's row says push), reason (string).
- target (string): the object the grasp aimed at (the one owning most cloud points
  between the pads, ``experiments.target``; empty for pushes); target_size (float64,
  m, its bounding radius); X_OG: 16 float64, the grasp pose in that object's frame
  at the attempt's start (NaN when unknown).
- lifted (list int32): indices of lifted objects in the scene before the attempt;
  lifted_names (list string).
- finger_width (float64, m, at close; NaN when unknown).
- perceive_wall_s, select_wall_s, execute_wall_s, sim_time_s (float64).
- cloud_G: list of [x, y, z, nx, ny, nz] float32, the processed cloud near the
  gripper, in the gripper frame G (metres), for learning a grasp metric: every
  point inside ``grasping.grasp_cloud.cloud_G_box``, the palm, the fingers at their widest and
  the region between the pads, grown by 2 cm.

Schema versions (``SCHEMA_VERSION``, stored in each Parquet file's metadata and
in the run's ``run.json``; files without one are version 1):
- 1: cloud_G held the points within a 0.1 m cube around G's origin, which cut
  the finger pads (y_G up to 0.118 m) short.
- 2: cloud_G covers the whole closing region (above). The columns are unchanged.
- 3: target, target_size and X_OG added (the failure analysis); pushes of the floating
  rig's rounds are rows too.
Parts of different versions never share a table: a resume across versions is refused.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from binpick.errors import OutputError, ScenarioError
from binpick.experiments.judge import GraspStatus
from binpick.io import atomic_write

SCHEMA_VERSION = 3
VERSION_KEY = b"binpick.attempts.schema_version"
PLANNER_ERROR = "planner_error"  # the outcome of an attempt whose planning raised
PUSH = "push"  # the outcome (and sampler) of a push's row: no grasp attempt
# The outcome column's values, in report order: the judge's statuses, then planner errors.
OUTCOMES = (*(status.value for status in GraspStatus), PLANNER_ERROR)
REMOVED_OUTCOMES = (GraspStatus.SUCCESS.value, GraspStatus.DOUBLE_PICK.value)

SCHEMA = pa.schema([
    ("scene_seed", pa.int64()),
    ("round", pa.int32()),
    ("attempt", pa.int32()),
    ("sampler", pa.string()),
    ("objects_before", pa.int32()),
    ("X_WG", pa.list_(pa.float64(), 16)),
    ("cost", pa.float64()),
    ("cost_terms", pa.map_(pa.string(), pa.float64())),
    ("outcome", pa.string()),
    ("reason", pa.string()),
    ("target", pa.string()),
    ("target_size", pa.float64()),
    ("X_OG", pa.list_(pa.float64(), 16)),
    ("lifted", pa.list_(pa.int32())),
    ("lifted_names", pa.list_(pa.string())),
    ("finger_width", pa.float64()),
    ("perceive_wall_s", pa.float64()),
    ("select_wall_s", pa.float64()),
    ("execute_wall_s", pa.float64()),
    ("sim_time_s", pa.float64()),
    ("cloud_G", pa.list_(pa.list_(pa.float32(), 6))),
], metadata={VERSION_KEY: str(SCHEMA_VERSION).encode()})

ATTEMPTS_DIR, ROUNDS_DIR = "attempts", "rounds"
PARTS_FIELD = "attempt_parts"  # in a round marker: the parts the round wrote
TABLE_NAME = "attempts.parquet"


class CorruptResultsError(OutputError):
    """A results file is unreadable; it is reported, never silently replaced."""


class SchemaVersionError(OutputError):
    """Results of another attempt-table schema version; they are never mixed with these."""


def version_mismatch(what: str, found: int) -> SchemaVersionError:
    """The error for results ``what`` written with schema version ``found``."""
    return SchemaVersionError(
        f"{what} holds attempt-table schema version {found}, but this binpick writes version "
        f"{SCHEMA_VERSION}; one table never mixes versions. Choose another --out, or finish "
        f"that run with the binpick version that started it")


def table_version(table: pa.Table) -> int:
    """The schema version a Parquet table was written with (1 when it records none)."""
    meta = table.schema.metadata or {}
    try:
        return int(meta.get(VERSION_KEY, b"1"))
    except ValueError:
        return -1  # unreadable: never equal to SCHEMA_VERSION


def attempt_row(**values) -> dict:
    """A row with every schema column; ``cloud_G`` may be an (N, 6) array."""
    missing = set(SCHEMA.names) - set(values)
    extra = set(values) - set(SCHEMA.names)
    if missing or extra:
        raise ScenarioError(f"attempt row: missing columns {sorted(missing)}, unknown columns "
                            f"{sorted(extra)}; expected exactly {SCHEMA.names}")
    row = dict(values)
    row["X_WG"] = [float(v) for v in np.asarray(values["X_WG"], float).reshape(16)]
    row["X_OG"] = [float(v) for v in np.asarray(values["X_OG"], float).reshape(16)]
    row["cloud_G"] = np.asarray(values["cloud_G"], np.float32).reshape(-1, 6).tolist()
    row["cost_terms"] = [(str(k), float(v)) for k, v in dict(values["cost_terms"]).items()]
    row["lifted"] = [int(i) for i in values["lifted"]]
    row["lifted_names"] = [str(n) for n in values["lifted_names"]]
    return row


def write_attempt(out: Path, row: dict) -> Path:
    """Write one attempt row as its own Parquet part, atomically."""
    path = Path(out) / ATTEMPTS_DIR / f"r{row['round']:05d}_a{row['attempt']:03d}.parquet"
    table = pa.Table.from_pylist([row], schema=SCHEMA)
    atomic_write(path, lambda p: pq.write_table(table, p))
    return path


def write_round_marker(out: Path, round_index: int, summary: dict) -> Path:
    """Mark a round finished, with its summary (JSON) and how many attempt parts it wrote
    (``PARTS_FIELD``, checked on resume), atomically."""
    path = Path(out) / ROUNDS_DIR / f"r{round_index:05d}.json"
    marker = {**summary, PARTS_FIELD: len(_round_parts(out, round_index))}
    atomic_write(path, lambda p: p.write_text(json.dumps(marker, indent=1)))
    return path


def _round_parts(out: Path, round_index: int) -> list[Path]:
    return sorted((Path(out) / ATTEMPTS_DIR).glob(f"r{round_index:05d}_a*.parquet"))


def finished_rounds(out: Path) -> dict[int, dict]:
    """Round index -> summary of every round whose marker exists."""
    rounds = _markers(out)
    for marker in rounds.values():
        marker.pop(PARTS_FIELD, None)
    return rounds


def _markers(out: Path) -> dict[int, dict]:
    rounds = {}
    for path in sorted((Path(out) / ROUNDS_DIR).glob("r*.json")):
        try:
            rounds[int(path.stem[1:])] = json.loads(path.read_text())
        except (ValueError, OSError) as e:
            raise CorruptResultsError(
                f"round marker {str(path)!r} is unreadable ({e}); delete it to redo that round"
            ) from None
    return rounds


def read_part(path: Path) -> pa.Table:
    """One Parquet file, checked against the schema; CorruptResultsError if it is not."""
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise CorruptResultsError(
            f"corrupt or partial Parquet file {str(path)!r}: {e}. It was left untouched; "
            f"move it away (or delete it) to redo its round"
        ) from None
    if table.schema.names != SCHEMA.names:
        raise CorruptResultsError(
            f"Parquet file {str(path)!r} has columns {table.schema.names}; "
            f"expected the binpick attempt schema"
        )
    found = table_version(table)
    if found != SCHEMA_VERSION:
        raise version_mismatch(f"Parquet file {str(path)!r}", found)
    return table


def attempt_parts(out: Path) -> list[Path]:
    return sorted((Path(out) / ATTEMPTS_DIR).glob("r*_a*.parquet"))


def check_results(out: Path) -> None:
    """Read every existing part and the consolidated table; raise on any corrupt file, and
    on a finished round whose parts are not the ones it wrote (one deleted, one extra)."""
    for path in attempt_parts(out):
        read_part(path)
    for round_index, marker in _markers(out).items():
        wrote = marker.get(PARTS_FIELD)
        if wrote is None:  # a marker of an older binpick: nothing to compare
            continue
        names = [p.name for p in _round_parts(out, round_index)]
        expected = [f"r{round_index:05d}_a{a:03d}.parquet" for a in range(wrote)]
        if names != expected:
            missing = sorted(set(expected) - set(names))
            extra = sorted(set(names) - set(expected))
            what = "; ".join(f"{word} {', '.join(files)}" for word, files
                             in (("missing", missing), ("extra", extra)) if files)
            raise CorruptResultsError(
                f"round {round_index} of {str(out)!r} finished with {wrote} attempt parts, "
                f"but the folder has {len(names)} ({what}); delete "
                f"{ROUNDS_DIR}/r{round_index:05d}.json to redo that round")
    table = Path(out) / TABLE_NAME
    if table.exists():
        read_part(table)


def drop_unfinished(out: Path, finished: Iterable[int]) -> list[Path]:
    """Remove attempt parts of rounds that never finished (they are redone, identically)."""
    done = set(finished)
    removed = []
    for path in attempt_parts(out):
        if int(path.name[1:6]) not in done:
            path.unlink()
            removed.append(path)
    for folder in (ATTEMPTS_DIR, ROUNDS_DIR):
        for tmp in (Path(out) / folder).glob("*.tmp"):
            tmp.unlink()
    return removed


def consolidate(out: Path) -> pa.Table:
    """All attempt parts as one table sorted by (round, attempt), written to attempts.parquet."""
    parts = [read_part(p) for p in attempt_parts(out)]
    table = (pa.concat_tables(parts) if parts else SCHEMA.empty_table())
    if len(table):
        table = table.sort_by([("round", "ascending"), ("attempt", "ascending")])
    atomic_write(Path(out) / TABLE_NAME, lambda p: pq.write_table(table, p))
    return table
