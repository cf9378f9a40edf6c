"""Crash-safe files and clean interrupts for long runs.

A run that is killed must leave every file either as it was or complete, never half
written: files are written to a temporary name in the same folder, flushed to disk and
renamed over the old one (atomic on POSIX). SIGTERM is turned into the same clean stop
as Ctrl-C, so the run saves what it has before it exits.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_open", "pause_hook_due", "sigterm_as_interrupt", "write_json_atomic", "write_text_atomic"]

#: Test-only hook (see :func:`pause_hook_due`): the environment variables it reads.
PAUSE_AT_ENV = "LARKIT_TEST_PAUSE_AT"
PAUSE_IN_ENV = "LARKIT_TEST_PAUSE_IN"
PAUSE_MARKER_ENV = "LARKIT_TEST_PAUSE_MARKER"
_paused_once = False


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """JSON (strict: no NaN) written atomically."""
    with atomic_open(path) as fh:
        json.dump(data, fh, indent=1, allow_nan=False, default=float)
        fh.write("\n")


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    with atomic_open(path) as fh:
        fh.write(text)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt in the main thread for the duration, and so does
    SIGINT even when the process started with it ignored (a background job of a
    non-interactive shell, where Python keeps it ignored and Ctrl-C or ``kill -INT``
    would otherwise be lost); both restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    old_int = signal.getsignal(signal.SIGINT)
    if old_int == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
        if old_int == signal.SIG_IGN:
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def pause_hook_due(path: str | os.PathLike[str], n_frames: int) -> bool:
    """Test-only hook: pause a run at a known frame until a signal arrives.

    An interrupt test cannot race the run it interrupts if the run waits for it. When the
    environment variable ``LARKIT_TEST_PAUSE_AT=k`` is set, the first trajectory writer
    in this process whose file name contains ``LARKIT_TEST_PAUSE_IN`` (any, if unset)
    and which has just flushed its ``k``-th frame writes the marker file
    ``LARKIT_TEST_PAUSE_MARKER`` (default: the trajectory's path + ``.paused``) and then
    blocks until a signal handler raises (Ctrl-C, SIGTERM under
    :func:`sigterm_as_interrupt`) or a signal kills the process. The test waits for the
    marker, then signals. Without the variable this returns at once.

    Parameters
    ----------
    path : path
        The trajectory file just flushed.
    n_frames : int
        How many frames it now holds.

    Returns
    -------
    bool
        Whether the caller must flush before this pauses (True only for the frame named).
    """
    global _paused_once
    at = os.environ.get(PAUSE_AT_ENV)
    if at is None or _paused_once or str(n_frames) != at.strip():
        return False
    if os.environ.get(PAUSE_IN_ENV, "") not in str(path):
        return False
    _paused_once = True
    return True


def pause_hook_wait(path: str | os.PathLike[str]) -> None:
    """Write the pause marker and block until a signal ends the wait (see :func:`pause_hook_due`)."""
    marker = Path(os.environ.get(PAUSE_MARKER_ENV) or f"{path}.paused")
    write_text_atomic(marker, f"{os.getpid()}\n")
    # Short sleeps, not signal.pause(): a signal landing between the marker and the wait
    # would be missed by pause(); a sleep returns to the interpreter, which runs the handler.
    deadline = time.monotonic() + 600.0  # a test that never signals must not leave a process forever
    while time.monotonic() < deadline:
        time.sleep(0.02)
    raise RuntimeError(f"{PAUSE_AT_ENV}: no signal arrived within 600 s of the pause marker {marker}")
