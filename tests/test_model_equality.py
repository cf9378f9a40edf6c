"""``Robot`` is comparable and hashable (issue 13, item 5): equal robots hash alike."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.model import Robot
from larkit.robots import get_robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return get_robot("pyramid34")


def rebuilt(r: Robot, **changes) -> Robot:
    """A fresh robot from copies of ``r``'s fields (no array shared), with some changed."""
    fields = dict(
        name=r.name, positions=r.positions.copy(), edges=r.edges.copy(), limits=r.limits, masses=r.masses.copy()
    )
    fields.update(changes)
    return Robot(**fields)


def test_equal_to_itself_and_to_a_copy(robot: Robot) -> None:
    twin = rebuilt(robot)
    assert robot == robot and robot == twin and not (robot != twin)
    assert hash(robot) == hash(twin)
    assert {robot: "x"}[twin] == "x" and len({robot, twin, get_robot("pyramid34")}) == 1


def test_negative_zero_is_zero(robot: Robot) -> None:
    """-0.0 == 0.0 elementwise, so the robots are equal and must hash alike."""
    pos = robot.positions.copy()
    i = int(np.flatnonzero(pos.reshape(-1) == 0.0)[0])
    pos.reshape(-1)[i] = -0.0
    twin = rebuilt(robot, positions=pos)
    assert twin == robot and hash(twin) == hash(robot)


@pytest.mark.parametrize("seed", range(5))
def test_any_difference_makes_them_unequal(robot: Robot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pos = robot.positions.copy()
    pos[rng.integers(robot.n_vertices), rng.integers(3)] += 10.0 ** -rng.integers(3, 12)
    masses = robot.masses.copy()
    masses[rng.integers(robot.n_vertices)] *= 1.5
    edges = robot.edges.copy()
    k = int(rng.integers(robot.n_edges))
    edges[k] = edges[k, ::-1]  # the same actuator, its ends swapped: another orientation of R
    for other in (
        rebuilt(robot, positions=pos),
        rebuilt(robot, masses=masses),
        rebuilt(robot, edges=edges),
        rebuilt(robot, name=robot.name + "'"),
        robot.with_limits(diameter=robot.limits.diameter * 1.01),
    ):
        assert other != robot and robot != other


def test_other_types_are_unequal(robot: Robot) -> None:
    assert robot != "pyramid34" and robot != robot.positions.tolist() and robot is not None
