"""Certified minimum of ``g(t)`` on ``[0, 1]`` by Lipschitz bisection: the one bisection of larkit.

If ``|g'(t)| <= l`` on ``[t0, t1]`` then ``g >= (g(t0) + g(t1) - l (t1 - t0)) / 2`` there.
Both certifiers of the straight-line motion between two configurations use this kernel:
the stand-alone :func:`larkit.constraints.sweep.certify_motion` and the motion step's own
:func:`larkit.step.certify.certify_segment` (which reuses the step's candidate set).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Bisection", "lipschitz_bisect"]

#: Most open intervals refined at once only to tighten a class minimum (``resolution``);
#: beyond it, refinement continues only where feasibility is not yet proven.
MAX_INTERVALS = 20_000
#: Hard cap on open intervals (memory and time): what is still unproven then is reported
#: as not certified (conservative), as at ``max_depth``.
HARD_MAX_INTERVALS = 2_000_000


@dataclass
class Bisection:
    """Outcome of :func:`lipschitz_bisect`, one entry per item (all ``(k,)``).

    Attributes
    ----------
    bound : ndarray
        Certified lower bound of ``min_t g``: the smallest interval bound over the final
        partition (proven intervals and those left unproven at ``max_depth``), capped by
        the smallest sample. Intervals dropped after a violation (``prune``) do not count.
    best : ndarray
        Smallest sampled value.
    t_min : ndarray
        Where the smallest sample lies.
    t_bad : ndarray
        Start of the first interval left unproven or first violating sample (inf if none).
    violated : ndarray of bool
        A sample ``< floor`` was found.
    uncertified : ndarray of bool
        ``max_depth`` (or the interval cap) reached without proof or violation.
    """

    bound: np.ndarray
    best: np.ndarray
    t_min: np.ndarray
    t_bad: np.ndarray
    violated: np.ndarray
    uncertified: np.ndarray


def lipschitz_bisect(
    g: Callable[[np.ndarray, np.ndarray], np.ndarray],
    lip: np.ndarray,
    g0: np.ndarray,
    g1: np.ndarray,
    floor: np.ndarray,
    max_depth: int,
    *,
    resolution: float = np.inf,
    prune: bool = True,
) -> Bisection:
    """Adaptive Lipschitz bisection, vectorised over all open intervals of all items.

    Parameters
    ----------
    g : callable
        ``g(items, t)`` evaluates items at parameters (both ``(j,)``).
    lip : ndarray (k,)
        Lipschitz constant of each item's ``g`` in ``t`` (units of g per unit t).
    g0, g1 : ndarray (k,)
        ``g`` at ``t = 0`` and ``t = 1``.
    floor : ndarray (k,)
        An interval is proven when its bound is ``>= floor``.
    max_depth : int
        Most bisections of one interval.
    resolution : float
        A proven interval stays open until its bound is within ``resolution`` of the
        smallest sample of all items (a tight minimum); ``inf``: proof alone closes it.
    prune : bool
        Stop refining an item's intervals that start after its first violating sample.
    """
    k = g0.shape[0]
    best = np.minimum(g0, g1)
    t_min = np.where(g0 <= g1, 0.0, 1.0)
    bound = np.full(k, np.inf)
    t_bad = np.full(k, np.inf)  # start of the first interval left unproven
    t_viol = np.where(g0 < floor, 0.0, np.where(g1 < floor, 1.0, np.inf))  # first violating sample
    item = np.arange(k)
    t0, t1, ga, gb = np.zeros(k), np.ones(k), g0.copy(), g1.copy()
    for depth in range(max_depth + 1):
        lb = np.minimum(0.5 * (ga + gb - lip[item] * (t1 - t0)), np.minimum(ga, gb))
        fl = floor[item]
        proven = lb >= fl
        if np.isfinite(resolution):
            target = float(best.min()) if best.size else 0.0
            done = proven & (lb >= target - resolution)
            if np.count_nonzero(~done) > MAX_INTERVALS:  # tightening the minimum costs too much: only prove
                done = proven
        else:
            done = proven
        np.minimum.at(bound, item[done], lb[done])
        live = ~done & (t0 < t_viol[item]) if prune else ~done
        if depth == max_depth or np.count_nonzero(live) > HARD_MAX_INTERVALS:
            np.minimum.at(bound, item[live], lb[live])  # resolution not met or unproven: their bound
            failing = live & ~proven
            np.minimum.at(t_bad, item[failing], t0[failing])
            break
        if not np.any(live):
            break
        item, t0, t1, ga, gb = item[live], t0[live], t1[live], ga[live], gb[live]
        tm = 0.5 * (t0 + t1)
        gm = g(item, tm)
        np.minimum.at(best, item, gm)
        hit = gm <= best[item]
        t_min[item[hit]] = tm[hit]
        bad = gm < floor[item]
        np.minimum.at(t_viol, item[bad], tm[bad])
        item = np.concatenate([item, item])
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        ga, gb = np.concatenate([ga, gm]), np.concatenate([gm, gb])
    violated = np.isfinite(t_viol)
    uncertified = ~violated & np.isfinite(t_bad)
    return Bisection(np.minimum(bound, best), best, t_min, np.minimum(t_bad, t_viol), violated, uncertified)
