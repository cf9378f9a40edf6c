"""``carriable`` rejects bad input with an InputError that names the argument, before the
solver sees it (NaN once reached Clarabel and came back as a "NumericalError" SolverError)."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.errors import InputError, SolverError
from larkit.statics import carriable, solve_statics
from test_statics import _tripod

CONTACTS = [0, 1, 2]


def _bad_positions() -> list[tuple[str, np.ndarray]]:
    pos = _tripod().positions
    out = []
    for value in (np.nan, np.inf, -np.inf):
        p = pos.copy()
        p[3, 2] = value
        out.append((f"{value}", p))
    out += [("one vertex short", pos[:-1]), ("2 columns", pos[:, :2]), ("flat", pos.ravel())]
    return out


@pytest.mark.parametrize("what, pos", _bad_positions(), ids=lambda v: v if isinstance(v, str) else "")
def test_bad_positions_are_an_input_error(what: str, pos: np.ndarray) -> None:
    with pytest.raises(InputError, match=r"positions: expected a finite \(4, 3\) array, got shape") as info:
        carriable(_tripod(), pos, CONTACTS)
    assert not isinstance(info.value, SolverError)
    with pytest.raises(InputError, match=r"positions: expected a finite \(4, 3\) array"):  # the same words
        solve_statics(_tripod(), pos, CONTACTS)


@pytest.mark.parametrize(
    "normals",
    [
        np.tile([0.0, 0.0, 1.0], (2, 1)),  # one per contact is 3
        np.tile([0.0, 0.0, 1.0], (4, 1)),
        np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, np.nan, 1.0]]),
        np.array([[0.0, 0.0, 1.0], [np.inf, 0.0, 1.0], [0.0, 0.0, 1.0]]),
        np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # no direction to normalise
        np.array([0.0, 0.0, 1.0]),
    ],
    ids=["2 rows", "4 rows", "nan", "inf", "zero", "one vector"],
)
def test_bad_normals_are_an_input_error(normals: np.ndarray) -> None:
    robot = _tripod()
    with pytest.raises(InputError, match=r"normals: expected a finite \(3, 3\) array of nonzero vectors"):
        carriable(robot, robot.positions, CONTACTS, normals=normals)


@pytest.mark.parametrize("gravity", [np.nan, np.inf, -1.0, -1e-12])
def test_bad_gravity_is_an_input_error(gravity: float) -> None:
    robot = _tripod()
    with pytest.raises(InputError, match=r"gravity: must be a finite number >= 0 m/s\^2"):
        carriable(robot, robot.positions, CONTACTS, gravity=gravity)


def test_good_input_of_every_accepted_form_is_solved_as_before() -> None:
    """Lists for arrays, unnormalised normals and zero gravity are accepted, and give what
    the canonical form gives."""
    robot = _tripod()
    ref = carriable(robot, robot.positions, CONTACTS, mu=0.5)
    assert ref.feasible
    lists = carriable(robot, robot.positions.tolist(), CONTACTS, mu=0.5, normals=[[0, 0, 2.5]] * 3)
    assert lists.feasible and lists.load_ratio == pytest.approx(ref.load_ratio, rel=1e-6)
    weightless = carriable(robot, robot.positions, CONTACTS, mu=0.5, gravity=0.0)
    assert weightless.feasible and weightless.load_ratio == pytest.approx(0.0, abs=1e-9)
