"""Reading a results folder (of ``binpick bench`` or ``binpick clear``) for a report.

A report reads what the run wrote and nothing else: ``run.json`` (the
settings), the attempt parts (so a run still going, or killed, can be
reported), the round markers and, when present, ``summary.json`` (for the
code version). The figures are computed from the rows and markers again, so
they are the same whether or not the run finished.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from binpick.errors import OutputError
from binpick.experiments import dataset, metrics
from binpick.experiments.clearing import summarize_clearing
from binpick.experiments.runner import RUN_FILE, read_run_file

STATION = "station"  # run.json's sampler for clearing runs


class NotARunError(OutputError):
    """A folder that holds no binpick run, or a run that has nothing to report yet."""


@dataclass(frozen=True)
class RunData:
    """One run, as the report needs it.

    kind: "bench" (floating-gripper clutter rounds) or "clear" (the iiwa station).
    settings: run.json (the scenario as plain data, rounds, sampler, versions).
    rows: the attempt rows (pushes included), sorted by (round, attempt).
    rounds: the finished rounds' markers, by round order.
    summary: the run's figures (``metrics.summarize`` or ``summarize_clearing``).
    code: what code made it (summary.json's "code", or {}).
    """

    folder: Path
    kind: str
    settings: dict
    rows: list[dict]
    rounds: list[dict]
    summary: dict
    code: dict

    @property
    def name(self) -> str:
        return self.folder.name or str(self.folder)

    @property
    def finished(self) -> bool:
        return len(self.rounds) >= int(self.settings.get("rounds", 0))

    @property
    def scenario(self) -> dict:
        return self.settings.get("scenario", {})


def load_run(folder: str | Path) -> RunData:
    """The run in ``folder``; NotARunError (or a dataset error) naming what is wrong."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NotARunError(f"{str(folder)!r} is not a folder; expected the --out folder of "
                           "binpick bench or binpick clear")
    run_file = folder / RUN_FILE
    if not run_file.is_file():
        raise NotARunError(f"{str(folder)!r} holds no binpick run (no {RUN_FILE}); expected the "
                           "--out folder of binpick bench or binpick clear")
    settings = read_run_file(folder)
    if "scenario" not in settings:
        raise dataset.CorruptResultsError(f"{str(run_file)!r} does not hold a run's settings")
    table = _read_rows(folder)
    if len(table) == 0:
        raise NotARunError(f"{str(folder)!r} has no attempts yet: nothing to report")
    rounds = [marker for _, marker in sorted(dataset.finished_rounds(folder).items())]
    kind = "clear" if settings.get("sampler") == STATION else "bench"
    if kind == "clear":
        summary = summarize_clearing(rounds)
    else:
        summary = metrics.summarize(table, [r for r in rounds if "objects" in r])
    code = {}
    summary_file = folder / "summary.json"
    if summary_file.is_file():
        try:
            code = json.loads(summary_file.read_text()).get("code", {}) or {}
        except (ValueError, OSError, AttributeError):
            code = {}
    return RunData(folder, kind, settings, table.to_pylist(), rounds, summary, code)


def _read_rows(folder: Path) -> pa.Table:
    """Every attempt part, refused if the parts are of more than one schema version."""
    parts = dataset.attempt_parts(folder)
    if not parts and (folder / dataset.TABLE_NAME).is_file():
        parts = [folder / dataset.TABLE_NAME]
    versions: dict[int, list[str]] = {}
    for path in parts:
        try:
            found = dataset.table_version(pq.read_table(path, columns=["round"]))
        except (pa.ArrowInvalid, OSError) as e:
            raise dataset.CorruptResultsError(f"corrupt or partial Parquet file {str(path)!r}: "
                                              f"{e}") from None
        versions.setdefault(found, []).append(path.name)
    if len(versions) > 1:
        listed = "; ".join(f"version {v}: {len(names)} files, e.g. {names[0]}"
                           for v, names in sorted(versions.items()))
        raise dataset.SchemaVersionError(f"{str(folder)!r} mixes attempt-table schema versions "
                                         f"({listed}); a report reads one version")
    tables = [dataset.read_part(path) for path in parts]
    if not tables:
        return dataset.SCHEMA.empty_table()
    table = pa.concat_tables(tables)
    return table.sort_by([("round", "ascending"), ("attempt", "ascending")])
