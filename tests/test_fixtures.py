"""Bit-identical trajectories: the API and the CLI against fixtures made before the refactor.

``tests/fixtures/trajectories.json`` holds the SHA-256, shape and dtype of every array
of representative runs, made at commit ba1182f (the code before the API and the shared
run driver) by ``tests/fixtures/make_trajectory_fixtures.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import larkit
from larkit.cli import main

FIXTURES = Path(__file__).parent / "fixtures"
sys.path.insert(0, str(FIXTURES))
from make_trajectory_fixtures import CASES, array_digest  # noqa: E402

EXPECTED = json.loads((FIXTURES / "trajectories.json").read_text())

#: The paper-faithful cases: the sound guard off (the default since issue 21).
OFF = {"min_sigma": 0}

#: The same runs as keyword arguments of the API (written by hand from CASES, not derived from the CLI).
KWARGS = {
    "loco-formation": ("pyramid34", {"cost": "formation", "max_steps": 40, **OFF}),
    "loco-min-rate": ("pyramid34", {"cost": "min-rate", "max_steps": 80, **OFF}),
    "loco-min-rate-norecovery": ("pyramid34", {"cost": "min-rate", "max_steps": 80, "recovery": False, **OFF}),
    "loco-sparse": ("pyramid34", {"cost": "sparse", "max_steps": 60, **OFF}),
    "loco-slope": ("pyramid34", {"terrain": "slope:5", "max_steps": 30, **OFF}),
    "loco-fault-sigma": ("octet-1x1x1", {"max_steps": 25, "fail_actuator": "3@0.5", "min_sigma": 0.01}),
    "morph-cube-paper": ("pyramid34", {"target": "cube", "iterations": 25, "points": 300, **OFF}),
    "morph-lshape-aligned-scaled": (
        "pyramid34",
        {"target": "l-shape", "placement": "aligned", "descent": "scaled", "iterations": 25, "points": 300, **OFF},
    ),
}
#: The quick ones run by default; the rest under -m slow.
QUICK = ("loco-formation", "loco-fault-sigma", "morph-cube-paper")


def test_fixture_cases_match_the_api_cases() -> None:
    assert set(EXPECTED) == set(CASES) == set(KWARGS)


def _api_digest(name: str, tmp: Path) -> dict:
    robot, kw = KWARGS[name]
    run = (larkit.morph if "target" in kw else larkit.locomote)(robot, **kw)
    path = larkit.save_trajectory(run.trajectory, tmp / f"{name}.npz")
    return array_digest(path)


@pytest.mark.parametrize("name", [n if n in QUICK else pytest.param(n, marks=pytest.mark.slow) for n in sorted(KWARGS)])
def test_api_trajectory_is_bit_identical_to_the_code_before(name: str, tmp_path: Path) -> None:
    got = _api_digest(name, tmp_path)
    want = EXPECTED[name]["arrays"]
    assert sorted(got) == sorted(want)
    for key in want:
        assert got[key] == want[key], key


@pytest.mark.parametrize("name", ["loco-fault-sigma", "morph-cube-paper"])
def test_cli_trajectory_is_bit_identical_to_the_api_and_the_code_before(name: str, tmp_path: Path) -> None:
    args = CASES[name]
    out = tmp_path / "cli"
    code = main([*args, "--out", str(out), "--quiet", *(["--no-figures"] if args[0] == "morph" else [])])
    assert code == EXPECTED[name]["exit"]
    assert array_digest(out / "trajectory.npz") == EXPECTED[name]["arrays"] == _api_digest(name, tmp_path)
