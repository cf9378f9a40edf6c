"""``kill -USR1`` on a running ``larkit`` prints every thread's stack and the run goes on:
the way to see where a run is stuck (the demo's SIGTERM test uses it when a run does not end)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from conftest import start_paused

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGUSR1"), reason="POSIX signals")


def test_sigusr1_prints_the_stacks_and_the_run_goes_on_to_a_clean_interrupt(tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = [sys.executable, "-m", "larkit", "locomote", "octahedron", "--max-steps", "30", "--out", str(out)]
    proc = start_paused(args, tmp_path / "paused", 3, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    lines: list[bytes] = []
    dumped = threading.Event()  # set at the paused frame's wait in the dump, or at the end of stderr

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if b"pause_hook_wait" in line:
                dumped.set()
        dumped.set()  # the process ended (a SIGUSR1 without a handler ends it)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    proc.send_signal(signal.SIGUSR1)
    assert dumped.wait(timeout=120)  # a guard against a run that neither dumps nor ends, not a race
    proc.send_signal(signal.SIGTERM)  # if SIGUSR1 ended the run, it ended with -10, not 130
    rc = proc.wait(timeout=120)
    reader.join(timeout=30)
    text = b"".join(lines).decode(errors="replace")
    assert "pause_hook_wait" in text and "(most recent call first)" in text, text
    assert rc == 130, text
    assert (out / "trajectory.npz").is_file()  # the interrupt saved what the run had done


def test_a_stderr_without_a_file_descriptor_does_not_stop_the_cli(tmp_path: Path, monkeypatch) -> None:
    """The demo runs each sub-run's ``main`` with stderr teed to its run.log, an object with no
    fileno(): the stack-dump hook falls back to the process's stderr and the run goes on."""
    from larkit.cli import main

    class Tee:  # write() only, as the demo's tee
        def __init__(self) -> None:
            self.text = ""

        def write(self, s: str) -> int:
            self.text += s
            return len(s)

        def flush(self) -> None:
            pass

    tee = Tee()
    monkeypatch.setattr(sys, "stderr", tee)
    assert main(["check", str(tmp_path / "missing.npz")]) == 2  # an ordinary answer, not an internal error
    assert "internal error" not in tee.text and "missing.npz" in tee.text
