"""Are the paper's stuck runs truly infeasible? (issue 14, item 4)

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/stuck_runs.py``.

Runs the paper's two runs that stop (pyramid34 along the S, no recovery, costs min-rate
and sparse) and records, at the step that ends each run, the QP that the step's general
backend called infeasible. For that QP it prints the least violation any motion can have
(the elastic phase-1 LP of ``larkit.step.infeasibility``) by two solvers: Clarabel (the
confirmation the step uses: the residual of its point is an upper bound, its dual
objective a lower bound) and HiGHS through ``scipy.optimize.linprog`` (a second,
independent solver of the same LP), and the threshold below which the problem would
count as feasible. Each row is one QP the run's last step confirmed (the step retries
with relaxed margins and halved dt, so there are several).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

import larkit.step.driver as driver
from larkit.locomotion.controller import LocomotionOptions
from larkit.locomotion.paths import resolve_path
from larkit.locomotion.rundir import run_locomotion
from larkit.qp import QPProblem
from larkit.robots import get_robot
from larkit.step.infeasibility import confirm_infeasible


def highs_least_violation(problem: QPProblem) -> float:
    G, h = problem.stacked_inequalities()
    A, N = problem.A, problem.n
    import scipy.sparse as sp

    col = lambda k: sp.csr_matrix(-np.ones((k, 1)))  # noqa: E731
    A_ub = sp.vstack(
        [sp.hstack([A, col(A.shape[0])]), sp.hstack([-A, col(A.shape[0])]), sp.hstack([G, col(G.shape[0])])]
    )
    b_ub = np.concatenate([problem.b, -problem.b, h])
    c = np.zeros(N + 1)
    c[-1] = 1.0
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * N + [(0, None)], method="highs")
    return float(res.fun) if res.status == 0 else float("nan")


def main() -> None:
    seen: list[tuple[QPProblem, object]] = []
    real = confirm_infeasible

    def recording(problem, first):  # type: ignore[no-untyped-def]
        conf = real(problem, first)
        seen.append((problem, conf))
        return conf

    driver.confirm_infeasible = recording  # type: ignore[assignment]
    robot = get_robot("pyramid34")
    print("| cost | stop | steps | QP rows | first answer | Clarabel: lower .. upper | HiGHS | threshold | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    for cost in ("min-rate", "sparse"):
        seen.clear()
        opts = LocomotionOptions(cost=cost, recovery=False)
        with tempfile.TemporaryDirectory() as d:
            s = run_locomotion(robot, lambda c: resolve_path("s-curve", c), opts, Path(d), figures=False, check=False)
        for problem, conf in seen:
            rows = problem.A.shape[0] + problem.G.shape[0]
            hi = highs_least_violation(problem)
            verdict = "infeasible" if conf.infeasible else "NOT confirmed"  # type: ignore[attr-defined]
            print(
                f"| {cost} | {s['stop_reason']} | {s['steps']} | {rows} | {conf.first[:40]} "  # type: ignore[attr-defined]
                f"| {conf.lower_bound:.3g} .. {conf.violation:.3g} | {hi:.3g} | {conf.threshold:.2g} | {verdict} |"  # type: ignore[attr-defined]
            )


if __name__ == "__main__":
    main()
