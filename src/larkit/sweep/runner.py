"""``larkit sweep``: the runs of a spec on Dask, their results in one tidy table.

Layout of ``--out DIR``::

    DIR/spec.toml          the spec as given (copied at the start)
    DIR/results.jsonl      one line per attempt, written as it arrives (what --resume reads)
    DIR/results.csv        one row per run (the last attempt), rewritten as results come in
    DIR/results.parquet    the same table, typed
    DIR/runs/<run>/        each run's own folder (trajectory, summary, figures, run.log)
    DIR/figures/*.png      the task's main metrics against the swept parameters
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..runio import sigterm_as_interrupt
from .spec import Run, SweepSpec, load_spec
from .table import ResultsTable, summary_scalars

__all__ = ["FINISHED", "SweepSettings", "run_sweep", "status_of"]

#: Statuses of a run whose result stands (``--resume`` skips them); anything else is run again.
FINISHED = frozenset({"ok", "stopped"})


@dataclass
class SweepSettings:
    spec: Path
    out: Path
    workers: int | None = None  # local cluster size (default 1)
    scheduler: str | None = None  # a running Dask scheduler's address instead
    resume: bool = False
    summaries_only: bool = False  # keep no run folder, only the table
    progress: bool = True  # a progress bar on stderr (when it is a terminal)
    figures: bool = True


def status_of(result: dict[str, Any] | None, error: str | None) -> str:
    """``ok`` (exit 0), ``stopped`` (exit 1: the task ended without completing or failed its
    check, a result in itself) or ``failed`` (bad exit, no summary, an exception, a lost worker)."""
    if error is not None or result is None or result.get("error"):
        return "failed"
    return {0: "ok", 1: "stopped"}.get(result["returncode"], "failed")


def run_sweep(settings: SweepSettings, say: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every run of the spec not yet finished, recording each as it ends.

    Returns
    -------
    dict
        ``runs`` (total), ``counts`` by status, ``skipped`` (finished before a resume),
        ``wall_time_s``, ``out`` and the ``figures`` written.

    Raises
    ------
    InputError
        A bad spec, ``--out`` holding another sweep without ``--resume``, a bad cluster option.
    KeyboardInterrupt
        On Ctrl-C or SIGTERM, after the table is written.
    """
    from .engine import Attempt, open_client, run_tasks
    from .worker import execute_run

    spec = load_spec(settings.spec)
    out = settings.out
    if settings.workers is not None and settings.scheduler is not None:
        raise InputError("--workers and --scheduler: give one (a local cluster or a running one)")
    if settings.workers is not None and settings.workers < 1:
        raise InputError(f"--workers must be at least 1, got {settings.workers}")
    if (out / "results.jsonl").exists() and not settings.resume:
        raise InputError(f"--out {out}: holds a sweep already; add --resume to continue it, or choose another folder")
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    if settings.spec.resolve() != (out / "spec.toml").resolve():
        shutil.copyfile(settings.spec, out / "spec.toml")

    by_id = {r.run_id: r for r in spec.runs}
    table = ResultsTable(out, [r.run_id for r in spec.runs], leading=list(spec.swept_keys))
    table.load()
    todo = [r for r in spec.runs if table.rows.get(r.run_id, {}).get("status") not in FINISHED]
    skipped = len(spec.runs) - len(todo)
    where = settings.scheduler or f"a local cluster of {settings.workers or 1}"
    say(f"larkit sweep: {len(spec.runs)} {spec.task} runs ({skipped} finished before), on {where}, writing {out}")
    bar = _bar(len(spec.runs), skipped, settings.progress)
    lines = settings.progress and isinstance(bar, _NoBar)  # not a terminal: one line per run instead
    done = [skipped]
    t0 = time.perf_counter()

    def on_attempt(attempt: Attempt) -> bool:
        run = by_id[attempt.key]
        result = attempt.value
        status = status_of(result, attempt.error)
        row = _row(spec, run, result, attempt, status, out, settings.summaries_only)
        table.record(row)
        final = status in FINISHED or attempt.number > 1
        if final:
            bar.update(1)
            done[0] += 1
        bar.set_postfix_str(f"last: {status}", refresh=True)
        if lines:
            head = f"[{done[0]}/{len(spec.runs)}]" if final else "[retry]"
            tail = f": {row['error']}" if row["error"] else ""
            say(f"{head} {_params_text(row, spec)} seed={run.seed}: {status}{tail}")
        return status not in FINISHED

    tasks = [
        (
            r.run_id,
            (r.argv, str(out / "runs" / r.run_id), not settings.summaries_only, settings.resume and spec.resumable),
        )
        for r in todo
    ]
    try:
        with sigterm_as_interrupt():
            try:
                if tasks:
                    with open_client(settings.workers, settings.scheduler) as client:
                        run_tasks(client, execute_run, tasks, on_attempt, retries=1)
            except KeyboardInterrupt:
                table.catch_up()
                say(f"larkit sweep: interrupted; finished results are in {out}; continue with --resume")
                raise
    finally:
        bar.close()
        table.close()
    table.flush()
    rows = [table.rows[r.run_id] for r in spec.runs if r.run_id in table.rows]
    counts = {s: sum(1 for row in rows if row["status"] == s) for s in ("ok", "stopped", "failed")}
    figures: list[str] = []
    if settings.figures:
        from .figures import plot_metrics

        figures = [str(p) for p in plot_metrics(rows, spec, out / "figures")]
    wall = time.perf_counter() - t0
    say(
        f"larkit sweep: {len(rows)} runs: {counts['ok']} ok, {counts['stopped']} stopped, {counts['failed']} failed "
        f"({wall:.1f} s); table: {out / 'results.parquet'}"
    )
    for row in rows:
        if row["status"] == "failed":
            say(f"  failed: {row['run']} {_params_text(row, spec)}: {row['error']}")
    return {"runs": len(spec.runs), "counts": counts, "skipped": skipped, "wall_time_s": wall, "out": str(out)} | {
        "figures": figures
    }


def _row(
    spec: SweepSpec, run: Run, result: dict[str, Any] | None, attempt: Any, status: str, out: Path, summaries_only: bool
) -> dict[str, Any]:
    row: dict[str, Any] = dict(run.swept)
    row.update(
        run=run.run_id,
        seed=run.seed,
        status=status,
        error=attempt.error if attempt.error is not None else (result or {}).get("error"),
        attempts=attempt.number,
        returncode=None if result is None else result["returncode"],
        wall_time_s=None if result is None else result["wall_time_s"],
        worker=None if result is None else result["worker"],
        dir=None if summaries_only else str(Path("runs") / run.run_id),
    )
    row.update(summary_scalars(None if result is None else result.get("summary"), set(row)))
    return row


def _params_text(row: dict[str, Any], spec: SweepSpec) -> str:
    return " ".join(f"{k}={row.get(k)}" for k in spec.swept_keys)


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(total: int, done: int, enabled: bool) -> Any:
    if not (enabled and sys.stderr.isatty()):
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="run", desc="sweep", file=sys.stderr, dynamic_ncols=True)
