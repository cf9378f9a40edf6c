"""Bit-identical trajectories: the API and the CLI against fixtures made before the refactor.

``tests/fixtures/trajectories.json`` holds the SHA-256, shape and dtype of every array
of representative runs, made at commit ba1182f (the code before the API and the shared
run driver) by ``tests/fixtures/make_trajectory_fixtures.py``.

The bits of a run depend on the arithmetic (the BLAS kernel above all: OpenBLAS's own
choice, or the one ``OPENBLAS_CORETYPE`` names) as well as on the code, so each case holds
one record per arithmetic it was made on, and a run must equal one of them in every array:
bit-identical to the code before on the same arithmetic. An arithmetic with no record
fails, naming itself and how to add its record.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"
sys.path.insert(0, str(FIXTURES))
from make_trajectory_fixtures import CASES, ONE_BLAS_THREAD, array_digest, machine_label, run_case  # noqa: E402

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


#: The API run of one case, in a process of its own with one BLAS thread, as the records
#: were made (the thread count is part of the arithmetic: on a 2-core AMD EPYC two threads
#: change loco-min-rate's bits).
_API_RUN = """
import sys
sys.path[:0] = [sys.argv[3], sys.argv[3] + "/fixtures"]
import larkit
from test_fixtures import KWARGS
robot, kw = KWARGS[sys.argv[1]]
run = (larkit.morph if "target" in kw else larkit.locomote)(robot, **kw)
larkit.save_trajectory(run.trajectory, sys.argv[2])
"""


def _api_digest(name: str, tmp: Path) -> dict:
    path = tmp / f"{name}.npz"
    cmd = [sys.executable, "-c", _API_RUN, name, str(path), str(Path(__file__).parent)]
    subprocess.run(cmd, env=ONE_BLAS_THREAD, check=True, timeout=900)
    return array_digest(path)


def _records(name: str) -> list[tuple[str, dict]]:
    """``(machine, arrays)`` of each arithmetic the case was recorded on."""
    case = EXPECTED[name]
    first = ("OpenBLAS's own kernel choice, SkylakeX (OPENBLAS_CORETYPE unset), sessions 1-5", case["arrays"])
    return [first, *((o["machine"], o["arrays"]) for o in case.get("other_arithmetic", []))]


def _assert_recorded(name: str, got: dict) -> None:
    records = _records(name)
    if any(got == arrays for _, arrays in records):
        return
    lines = [f"{name}: not bit-identical to any of its {len(records)} records; this machine: {machine_label()}"]
    for machine, arrays in records:
        differ = sorted(k for k in set(got) | set(arrays) if got.get(k) != arrays.get(k))
        lines.append(f"  against {machine}: {', '.join(differ)} differ")
    lines.append(
        "  a new arithmetic: on the commit that made the records, run tests/fixtures/make_trajectory_fixtures.py "
        "--add-arithmetic tests/fixtures/trajectories.json (docs/testing.md)"
    )
    raise AssertionError("\n".join(lines))


def test_every_record_of_a_case_has_the_same_arrays() -> None:
    """Records differ in bits, never in which arrays a run writes or their shapes and dtypes."""
    for name in EXPECTED:
        (_, first), *others = _records(name)
        for machine, arrays in others:
            assert {k: (v["shape"], v["dtype"]) for k, v in arrays.items()} == {
                k: (v["shape"], v["dtype"]) for k, v in first.items()
            }, f"{name}: {machine}"


@pytest.mark.parametrize("name", [n if n in QUICK else pytest.param(n, marks=pytest.mark.slow) for n in sorted(KWARGS)])
def test_api_trajectory_is_bit_identical_to_the_code_before(name: str, tmp_path: Path) -> None:
    _assert_recorded(name, _api_digest(name, tmp_path))


@pytest.mark.parametrize("name", ["loco-fault-sigma", "morph-cube-paper"])
def test_cli_trajectory_is_bit_identical_to_the_api_and_the_code_before(name: str, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    assert run_case(CASES[name], out) == EXPECTED[name]["exit"]
    cli = array_digest(out / "trajectory.npz")
    assert cli == _api_digest(name, tmp_path)
    _assert_recorded(name, cli)
