"""What runs on a Dask worker: one ``larkit`` command, in process, as the CLI would run it.

The worker calls :func:`larkit.cli.main` with the run's command line and ``--out DIR``,
then reads ``DIR/summary.json``: the run folder is the interface between a task and a
sweep, so a task that changes its internals changes nothing here. Workers run one task
at a time (one thread each), so redirecting ``sys.stdout``/``sys.stderr`` to the run's log
is safe.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["execute_run", "run_cli", "saved_state"]

#: A worker's numerical libraries get one thread each: the cores are shared by the workers.
_THREADS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def worker_address() -> str:
    """The Dask worker's address, or ``"local"`` when not on a worker."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def run_cli(argv: list[str] | tuple[str, ...], log: Path | None) -> tuple[int, float, str]:
    """Run ``larkit ARGV`` in this process, its output to ``log``.

    Returns
    -------
    (int, float, str)
        The exit status (0, 1, 2 or 130 as the CLI defines them), the wall time in s and
        the last line the command printed on stderr (its error line when it failed).
    """
    import matplotlib

    from ..cli import main

    for key, value in _THREADS_ENV.items():
        os.environ.setdefault(key, value)
    matplotlib.use("Agg")
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if log is not None:
            log.parent.mkdir(parents=True, exist_ok=True)
            fh = stack.enter_context(log.open("w"))
        else:
            fh = stack.enter_context(open(os.devnull, "w"))
        err = _Tee(fh)
        stack.enter_context(contextlib.redirect_stdout(fh))
        stack.enter_context(contextlib.redirect_stderr(err))  # type: ignore[type-var]
        try:
            rc = main(list(argv))
        except SystemExit as exc:  # argparse on a bad command line
            rc = exc.code if isinstance(exc.code, int) else 2
        except Exception as exc:  # a bug in a task: recorded for this run, never the sweep's end
            print(f"larkit {argv[0]}: internal error: {exc.__class__.__name__}: {exc}", file=err)
            rc = 3
    return int(rc), time.perf_counter() - t0, err.last


class _Tee:
    """A stderr that writes to the log and keeps the last non-empty line."""

    def __init__(self, fh: Any) -> None:
        self.fh = fh
        self.last = ""

    def write(self, text: str) -> int:
        lines = [ln for ln in text.strip().splitlines() if ln.strip()]
        if lines:
            self.last = lines[-1].strip()
        return int(self.fh.write(text))

    def flush(self) -> None:
        self.fh.flush()

    def isatty(self) -> bool:
        return False


def saved_state(out: Path) -> str:
    """``"done"``, ``"partial"`` (an interrupted run its task can resume) or ``"none"``."""
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, json.JSONDecodeError):
        summary = None
    if isinstance(summary, dict) and summary.get("complete"):
        return "done"
    return "partial" if (out / "trajectory.npz").exists() and (out / "run.json").exists() else "none"


def execute_run(argv: tuple[str, ...], run_dir: str, keep: bool = True, resume: bool = False) -> dict[str, Any]:
    """One run of a sweep, on a worker: ``larkit ARGV --out RUN_DIR``, then its summary.

    Parameters
    ----------
    argv : tuple of str
        The task's command line without ``--out`` (the task name first, ``--quiet`` when the
        task has it).
    run_dir : str
        The run's folder. With ``keep=False`` the run writes to a temporary folder that is
        removed once its summary is read (``--summaries-only``).
    resume : bool
        An interrupted run saved in ``run_dir`` is continued with the task's ``--resume``
        (the caller passes it only for tasks that have that option).

    Returns
    -------
    dict
        ``returncode``, ``wall_time_s``, ``worker``, ``error`` (None or one line) and
        ``summary`` (the run's summary.json, or None when it wrote none).
    """
    target = Path(run_dir)
    tmp = None if keep else Path(tempfile.mkdtemp(prefix="larkit-run-"))
    out = target if tmp is None else tmp / "run"
    try:
        if keep and resume and saved_state(out) == "partial":
            quiet = ["--quiet"] if "--quiet" in argv else []
            rc, wall, last = run_cli([argv[0], "--resume", str(out), *quiet], out / "resume.log")
        else:
            if keep and out.exists():
                shutil.rmtree(out)  # a failed or killed earlier attempt: start clean
            rc, wall, last = run_cli([*argv, "--out", str(out)], out / "run.log" if keep else None)
        try:
            summary = json.loads((out / "summary.json").read_text())
        except (OSError, json.JSONDecodeError) as exc:
            summary = None
            if rc in (0, 1):
                last = f"no summary.json ({exc.__class__.__name__})"
        error = None if rc in (0, 1) and summary is not None else (last or f"exit status {rc}")
        return {"returncode": rc, "wall_time_s": wall, "worker": worker_address(), "error": error, "summary": summary}
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
