"""The malformed-input corpus: one clear line, exit status 2, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from larkit.errors import InfeasibleStartError, NotRigidError
from larkit.preflight import require_controllable, require_feasible_start
from larkit.robot_io import load_robot

CORPUS = Path(__file__).parent / "corpus"
EXPECTED = json.loads((CORPUS / "expected.json").read_text())


def _larkit(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "larkit", *args], capture_output=True, text=True, timeout=120)


def test_every_corpus_file_is_listed() -> None:
    listed = {name for group in EXPECTED.values() for name in group}
    on_disk = {p.name for p in (CORPUS / "robots").iterdir()}
    assert listed == on_disk


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["robots"].items()))
def test_malformed_robot_file(name: str, message: str) -> None:
    path = CORPUS / "robots" / name
    proc = _larkit("info", str(path))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert str(path) in lines[0] and message in lines[0], lines[0]


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["infeasible_starts"].items()))
def test_infeasible_start_is_refused_with_the_constraints_named(name: str, message: str) -> None:
    robot = load_robot(CORPUS / "robots" / name)
    with pytest.raises(InfeasibleStartError, match="the start violates") as err:
        require_feasible_start(robot)
    assert message in str(err.value)


def test_non_rigid_robot_is_refused_where_control_needs_it() -> None:
    robot = load_robot(CORPUS / "robots" / "not_rigid.json")
    with pytest.raises(NotRigidError, match=EXPECTED["not_controllable"]["not_rigid.json"]):
        require_controllable(robot)
