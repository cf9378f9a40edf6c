"""The tidy results table of a sweep: one row per run, kept safe as results come in.

Every attempt's row is appended to ``results.jsonl`` (flushed to the OS, synced to disk
within 0.2 s) the moment it arrives: that journal is what ``--resume`` reads, and a killed sweep loses nothing in it.
``results.csv`` and ``results.parquet`` are rewritten from it atomically, at most once a
second while the sweep runs (less often when the table is large) and always at its end
or interrupt.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from pathlib import Path
from typing import Any

from ..runio import atomic_open

__all__ = ["BASE_COLUMNS", "ResultsTable", "summary_scalars"]

#: The columns every row has, after the swept parameters.
BASE_COLUMNS = ("run", "seed", "status", "error", "attempts", "returncode", "wall_time_s", "worker", "dir")

#: The shortest time between two rewrites of the tables while a sweep runs, s; a table
#: that takes longer to write waits ten times its write time, so writing stays below ~10%.
_FLUSH_INTERVAL_S = 1.0
_FLUSH_SHARE = 10.0
#: The journal is flushed to the OS at every row (a killed sweep loses nothing) and synced
#: to disk at most this often (an fsync per row capped the client at ~150 rows/s, measured
#: by benchmarks/bench_sweep.py), and at close.
_SYNC_INTERVAL_S = 0.2


def summary_scalars(summary: dict[str, Any] | None, taken: set[str]) -> dict[str, Any]:
    """The scalars (numbers, booleans, strings, nulls) of a run's summary.

    A key that is already a column (a parameter such as ``speed``, or ``wall_time_s``) is
    prefixed ``summary_``: the task's own record of it is kept beside the sweep's.
    Non-finite floats become None (null in both files).
    """
    out: dict[str, Any] = {}
    for key, value in (summary or {}).items():
        if isinstance(value, dict | list):
            continue
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        out[f"summary_{key}" if key in taken else key] = value
    return out


class ResultsTable:
    """Rows by run, in the order of the spec, mirrored to the journal and the two tables."""

    def __init__(self, out: Path, order: list[str], leading: list[str]) -> None:
        self.out = out
        self.leading = list(leading)  # the swept parameters: the first columns
        self.journal = out / "results.jsonl"
        self.rows: dict[str, dict[str, Any]] = {}
        self.order = list(order)
        self._last_flush = 0.0
        self._flush_cost = 0.0
        self._last_sync = 0.0
        self._fh: io.TextIOWrapper | None = None

    def load(self) -> int:
        """Read the journal (the last row of each run wins); returns the rows read."""
        try:
            lines = self.journal.read_text().splitlines()
        except OSError:
            return 0
        for line in lines:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill: that attempt is run again
            if isinstance(row, dict) and "run" in row:
                self.rows[row["run"]] = row
        for run in self.rows:
            if run not in self.order:
                self.order.append(run)
        return len(self.rows)

    def record(self, row: dict[str, Any]) -> None:
        """Add or replace a run's row: journal now, tables within a second."""
        if self._fh is None:
            self.out.mkdir(parents=True, exist_ok=True)
            self._fh = self.journal.open("a", encoding="utf-8")
        self._fh.write(json.dumps(row, allow_nan=False, default=str) + "\n")
        self._fh.flush()
        if time.monotonic() - self._last_sync >= _SYNC_INTERVAL_S:
            os.fsync(self._fh.fileno())
            self._last_sync = time.monotonic()
        self.rows[row["run"]] = row
        if row["run"] not in self.order:
            self.order.append(row["run"])
        if time.monotonic() - self._last_flush >= max(_FLUSH_INTERVAL_S, _FLUSH_SHARE * self._flush_cost):
            self.flush()

    def ordered(self) -> list[dict[str, Any]]:
        return [self.rows[r] for r in self.order if r in self.rows]

    def columns(self, leading: list[str]) -> list[str]:
        cols = [*leading, *BASE_COLUMNS]
        for row in self.ordered():
            cols += [k for k in row if k not in cols]
        return cols

    def flush(self) -> None:
        """Rewrite results.csv and results.parquet from the rows (atomically)."""
        t0 = time.monotonic()
        rows = self.ordered()
        cols = self.columns(self.leading)
        with atomic_open(self.out / "results.csv") as fh:
            writer = csv.writer(fh)
            writer.writerow(cols)
            for row in rows:
                writer.writerow(["" if row.get(c) is None else row.get(c) for c in cols])
        _write_parquet(self.out / "results.parquet", cols, rows)
        self._last_flush = time.monotonic()
        self._flush_cost = self._last_flush - t0

    def catch_up(self) -> None:
        """After an interrupt: the journal is the record, so re-read it and rewrite the tables.

        A signal can land between a row's journal line and its entry in ``rows``; the table
        then follows the journal, not the half-updated memory.
        """
        self.close()
        self.load()
        self.flush()

    def close(self) -> None:
        if self._fh is not None:
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None


def _write_parquet(path: Path, cols: list[str], rows: list[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = []
    for c in cols:
        values = [row.get(c) for row in rows]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types across runs: kept as text
            arrays.append(pa.array([None if v is None else str(v) for v in values], type=pa.string()))
    table = pa.Table.from_arrays(arrays, names=cols)
    with atomic_open(path, "wb") as fh:
        pq.write_table(table, fh)
