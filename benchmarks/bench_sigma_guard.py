"""The sound guard's cost per step: pyramid34's S, guard off, guard on (dense SVD), guard on (fast).

Three controllers run the formation S from the settled start in lock step, one step of
each in turn, so that the load of a shared machine falls on all three alike:

- ``off``: no guard (``min_sigma=None``, the paper);
- ``on, dense SVD``: the guard as first built (issue 21): a dense SVD of H and of R at the
  start of every step, at every trial point and at every landing, nothing shared;
- ``on``: the guard as it runs (``step/sigma_gram.py``): one Gram matrix ``R^T R`` shared by
  sigma(H) and sigma(R), a LAPACK ``syevr`` for the smallest eigenpair (more only inside the
  cluster cap), cached by configuration so the next step's start reuses the landing's
  solve, trial points proven above the floor by Weyl's bound skipped, and a sigma far
  above its floor cut lazily (only when a QP solution breaks its cut).

Medians of the per-step times (ms) and the ratios to ``off``, all from this one run.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sigma_guard.py [STEPS] [REPEATS]
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import scipy.sparse as sp

import larkit.step.driver as driver
import larkit.step.sigma as sigma
import larkit.step.sigma_gram as sigma_gram
from larkit.kinematics import centre_of_mass
from larkit.locomotion.controller import Controller, LocomotionOptions, place_robot
from larkit.locomotion.paths import resolve_path
from larkit.locomotion.recovery import RecoveryState
from larkit.robots import get_robot
from larkit.tolerances import TOL


@contextmanager
def dense_svd_guard() -> Iterator[None]:
    """The first guard: dense SVDs everywhere, no cache, no Weyl skip, every cut eager."""
    saved = sigma_gram.low_triplets_both, driver.weyl_bound, driver._lazy

    def svd_both(positions, edges, R, held, cap):  # type: ignore[no-untyped-def]
        N = R.shape[1]
        H = sp.vstack([R, held], format="csr").toarray()
        return sigma_gram.svd_triplets(H, N - 1, cap), sigma_gram.svd_triplets(R.toarray(), N - 7, cap)

    sigma_gram.low_triplets_both = svd_both  # type: ignore[assignment]
    driver.weyl_bound = lambda R0, R1: float("inf")  # type: ignore[assignment]
    driver._lazy = lambda *a: False  # type: ignore[assignment]
    try:
        yield
    finally:
        sigma_gram.low_triplets_both, driver.weyl_bound, driver._lazy = saved  # type: ignore[assignment]


class Runner:
    def __init__(self, min_sigma: float | None, dense: bool) -> None:
        robot = get_robot("pyramid34")
        start = place_robot(robot, None)
        path = resolve_path("s-curve", centre_of_mass(start, robot.masses))
        self.ctl = Controller(robot, path, LocomotionOptions(cost="formation", min_sigma=min_sigma), None)
        self.pos, self.t, self.wp, self.rs = start, 0.0, 0, RecoveryState()
        self.dense = dense
        self.times: list[float] = []
        self.done = False

    def step(self) -> None:
        if self.done:
            return
        with dense_svd_guard() if self.dense else _nothing():
            t0 = time.perf_counter()
            rec, self.rs, _stop = self.ctl.step(self.pos, self.t, self.wp, self.rs)
            self.times.append(time.perf_counter() - t0)
        if rec is None:
            self.done = True
            return
        self.pos, self.t = rec.positions, rec.time
        self.wp = self.ctl.next_waypoint(self.pos, self.wp)


@contextmanager
def _nothing() -> Iterator[None]:
    yield


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    labels = ("off (--min-sigma 0)", f"on ({TOL.sound_sigma:g}), dense SVD", f"on ({TOL.sound_sigma:g})")
    times: list[list[float]] = [[], [], []]
    for _ in range(repeats):
        sigma_gram.clear_cache()
        runners = [Runner(None, False), Runner(TOL.sound_sigma, True), Runner(TOL.sound_sigma, False)]
        for _k in range(steps):
            for r in runners:
                r.step()
        for i, r in enumerate(runners):
            times[i] += r.times
    assert sigma.sigma_cuts is not None  # (the module the guard's cuts come from)
    med = [float(np.median(t)) * 1e3 for t in times]
    print(f"pyramid34 formation S, {steps} steps x {repeats} repeats, the three in lock step")
    print(f"{'guard':<28} {'steps':>6} {'median ms':>10} {'ratio to off':>13}")
    for lab, t, m in zip(labels, times, med, strict=True):
        print(f"{lab:<28} {len(t):>6} {m:>10.2f} {m / med[0]:>13.2f}")


if __name__ == "__main__":
    main()
