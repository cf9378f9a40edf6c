"""The segment distance's point and parallel thresholds, as documented, at scales away from 1 m.

``segments._REL_EPS``: a squared length below ``1e-14`` of the larger squared length is a
point (its parameter is 0); a Gram determinant below ``1e-14 a e`` is parallel (an overlap
takes its middle). Both thresholds are relative, so they must act the same on 10 m and on
1 cm segments; the closest-point parameters are checked against a dense scan of the
tiny or parallel segment.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints.segments import segment_distance

JIT = [False, True] if kernels.available() else [False]


def _sd(jit: bool, *segs):
    with kernels.use_jit(jit), warnings.catch_warnings():
        warnings.simplefilter("error")  # degenerate input is handled, never warned about
        return segment_distance(*(np.atleast_2d(np.asarray(v, float)) for v in segs))


@pytest.mark.parametrize("jit", JIT)
@pytest.mark.parametrize("length", [10.0, 0.01])
def test_a_short_segment_is_a_point_exactly_below_the_relative_threshold(jit: bool, length: float) -> None:
    """A segment of squared length 0.5e-14 (below) or 2e-14 (above) of the other's, across
    the other's middle: below it is a point (s = 0), above it is a segment whose closest
    point is its own middle (s = 1/2, by symmetry); the distance is the gap either way."""
    gap = 0.3 * length
    other = ([0.0, -length / 2, gap], [0.0, length / 2, gap])  # along y, above the origin
    for rel, s_want in ((0.5e-14, 0.0), (2e-14, 0.5)):
        h = 0.5 * np.sqrt(rel) * length  # half the short segment: (2 h)^2 = rel * length^2
        short = ([-h, 0.0, 0.0], [h, 0.0, 0.0])  # along x, centred under the other
        for first in (True, False):
            segs = (*short, *other) if first else (*other, *short)
            sd = _sd(jit, *segs)
            assert sd.distance[0] == pytest.approx(gap, rel=1e-12)
            param = sd.s[0] if first else sd.t[0]
            assert param == pytest.approx(s_want, abs=1e-9), (rel, first)
            np.testing.assert_allclose(abs(sd.normal[0, 2]), 1.0, atol=1e-9)
    # oblique to the other, below the threshold: still a point, its parameter exactly 0
    h = 0.5 * np.sqrt(0.5e-14) * length / np.sqrt(2.0)
    short = ([-h, -h, 0.0], [h, h, 0.0])
    sd = _sd(jit, *short, *other)
    assert sd.s[0] == 0.0 and sd.distance[0] == pytest.approx(np.hypot(h, gap), rel=1e-12)
    sd = _sd(jit, *other, *short)
    assert sd.t[0] == 0.0 and sd.distance[0] == pytest.approx(np.hypot(h, gap), rel=1e-12)


@pytest.mark.parametrize("jit", JIT)
def test_points_warn_nothing(jit: bool) -> None:
    """Zero-length segments (one or both) give the point distances without a warning."""
    p = np.array([[0.0, 0, 0], [0.0, 0, 0], [1.0, 2, 2]])
    q = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 2, 2]])
    r = np.array([[1.0, 2, 2], [0.5, 1, 0], [0.0, 0, 0]])
    w = np.array([[3.0, 2, 2], [0.5, 1, 0], [0.0, 0, 0]])
    sd = _sd(jit, p, q, r, w)
    np.testing.assert_allclose(sd.distance, [3.0, 1.0, 3.0], rtol=0, atol=1e-12)
    assert sd.s[0] == 0.0 and sd.t[1] == 0.0 and sd.s[2] == 0.0 and sd.t[2] == 0.0
    assert sd.s[1] == pytest.approx(0.5) and sd.t[0] == 0.0


@pytest.mark.parametrize("jit", JIT)
@pytest.mark.parametrize("length", [10.0, 0.01])
def test_nearly_parallel_overlap_takes_the_middle_at_any_scale(jit: bool, length: float) -> None:
    """Two segments of the same length, the second shifted along by a quarter and tilted
    by a Gram ratio ``denom / (a e)`` of 1e-15 (parallel by the documented rule): the
    closest points are the middle of the overlap, s = 5/8 on the first, t = 3/8 on the
    second, at any length; the distance is the exact one (dense scan)."""
    L = length
    gap = 0.2 * L
    tilt = np.sqrt(1e-15)  # sin^2 of the angle between them = denom / (a e)
    p, q = np.array([0.0, 0, 0]), np.array([L, 0, 0])
    r = np.array([0.25 * L, 0, gap])
    w = r + L * np.array([np.cos(tilt), np.sin(tilt), 0.0])
    sd = _sd(jit, p, q, r, w)
    assert sd.s[0] == pytest.approx(0.625, abs=1e-6)
    assert sd.t[0] == pytest.approx(0.375, abs=1e-6)
    s = np.linspace(0, 1, 801)
    P = p + s[:, None] * (q - p)
    Q = r + s[:, None] * (w - r)
    scan = np.sqrt(((P[:, None] - Q[None]) ** 2).sum(-1)).min()
    assert scan - 1e-9 * L <= sd.distance[0] <= scan + 1e-12 * L
