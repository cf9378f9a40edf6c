"""The checker at its degenerate edges (issue 22): an actuator through zero length at an end
of a step, a NaN position, a trajectory of one frame. Expected values are derived by hand
or by dense sampling of the straight-line motion, never from the code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from larkit.check import check_trajectory
from larkit.check_between import straight_line_rates
from test_check_strength import traj


def _sampled_rate(P0: np.ndarray, P1: np.ndarray, edges: np.ndarray, dt: float, n: int = 20001) -> np.ndarray:
    """Largest |dL/dt| by finite differences of L along the straight-line step (S = 1)."""
    s = np.linspace(0.0, 1.0, n)[:, None, None]
    P = P0[0] + s * (P1[0] - P0[0])
    L = np.linalg.norm(P[:, edges[:, 0]] - P[:, edges[:, 1]], axis=2)
    return np.max(np.abs(np.diff(L, axis=0)), axis=0) * (n - 1) / dt


def test_a_zero_length_end_has_the_rate_of_its_motion() -> None:
    """Actuator 0-1 starts at zero length (both joints at the origin) and ends 3-4-0 apart:
    L(s) = 5 s, so |dL/dt| = 5 / dt all along; the same ending at zero length. Not inf:
    the rate is finite and exact."""
    P0 = np.array([[[0.0, 0, 0], [0, 0, 0], [1, 1, 1], [4, 5, 1]]])
    P1 = np.array([[[0.0, 0, 0], [3, 4, 0], [1, 1, 1], [1, 1, 1]]])
    edges = np.array([[0, 1], [2, 3]])
    rate = straight_line_rates(P0, P1, edges, np.array([0.5]))
    assert rate[0].tolist() == [10.0, 10.0]


@pytest.mark.parametrize("seed", range(4))
def test_rates_through_a_zero_length_end_agree_with_dense_sampling(seed: int) -> None:
    """Seeded random steps where each actuator has zero length at one end (alternating):
    the rate equals the finite-difference maximum of |dL/dt| (L is linear there) within
    the sampling error, and is never below it."""
    rng = np.random.default_rng(seed)
    n = 8
    P0 = rng.normal(size=(1, n, 3))
    P1 = P0 + rng.normal(scale=0.3, size=P0.shape)
    edges = np.array([[i, i + 1] for i in range(0, n, 2)])
    P0[0, edges[::2, 1]] = P0[0, edges[::2, 0]]  # zero length at the start
    P1[0, edges[1::2, 1]] = P1[0, edges[1::2, 0]]  # zero length at the end
    dt = float(rng.uniform(0.05, 1.0))
    rate = straight_line_rates(P0, P1, edges, np.array([dt]))[0]
    sampled = _sampled_rate(P0, P1, edges, dt)
    assert np.all(np.isfinite(rate))
    assert np.all(rate >= sampled * (1 - 1e-9))
    np.testing.assert_allclose(rate, sampled, rtol=1e-6)


def test_a_nan_position_never_gives_a_passing_rate() -> None:
    """A NaN joint (``Trajectory`` rejects them; a direct caller may pass one) makes the
    rate inf, not a passing 0."""
    P0 = np.array([[[0.0, 0, 0], [1, 0, 0]]])
    P1 = np.array([[[0.0, 0, 0], [math.nan, 0, 0]]])
    assert straight_line_rates(P0, P1, np.array([[0, 1]]), np.array([0.1]))[0, 0] == math.inf


def _tetra(frames: int) -> object:
    P = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 0.9, 0], [0.5, 0.3, 0.8]])
    edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    moves = [P + np.array([0.01 * k, 0, 0]) for k in range(frames)]
    return traj(moves, edges, rate_limit=1.0, min_angle=0.1)


def test_a_one_frame_report_lists_every_class_of_a_longer_one() -> None:
    """The report's classes do not depend on the number of frames: one frame has no
    transition, so each between-frames class is listed empty ("no transition of this kind")
    and passes; two frames list the same classes, in the same order."""
    one, two = check_trajectory(_tetra(1)), check_trajectory(_tetra(2))
    names_one = [r.name for r in one.results]
    assert names_one == [r.name for r in two.results]
    between = [r for r in one.results if r.where == "no transition of this kind"]
    assert between, "no between-frames class listed for one frame"
    assert all(r.ok and r.n_violations == 0 and r.worst == math.inf for r in between)
    assert one.ok
