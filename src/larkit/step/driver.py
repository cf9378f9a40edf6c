r"""Algorithm 1 (NextConfig) of the paper: one constraint-respecting motion step.

Solves the DesiredMotion QP (eq. 13) with the task's equalities ``A_eq x_dot = b_eq``,
actuator rate limits ``|R x_dot| <= v_max`` and linearised constraints (eq. 12) in the
margin form ``g(y) + grad g(y) . (x + t dt x_dot - y) >= margin``, takes the step, checks
every constraint at the new configuration, adds the violated ones, and repeats; then
certifies the straight-line motion between the two configurations. See
``docs/algorithm1.md`` for the algorithm as implemented and where it departs from the
paper.

The parts: :mod:`.rounds` (the QP and its solves), :mod:`.cuts` (the linearised
constraints and the candidate set), :mod:`.certify` (between steps), :mod:`.structure`
(per-graph cached patterns), :mod:`.sigma` (the smallest singular value of H).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintOptions
from ..model import Robot
from ..tolerances import TOL
from .certify import certify_step, motion_bounds, sweep_certifier
from .cuts import Candidates, Cuts, active_names, free_coordinates, take_rows, trial_violations
from .rounds import StepQP
from .sigma import singular_value_floor
from .structure import static_for
from .types import FactorCache, StepOptions, StepResult, check_step_args

if TYPE_CHECKING:
    from ..objectives import Objective

__all__ = ["FactorCache", "StepOptions", "StepResult", "next_config"]


def next_config(
    robot: Robot,
    positions: np.ndarray,
    objective: Objective,
    dt: float,
    *,
    A_eq: sp.spmatrix | np.ndarray | None = None,
    b_eq: np.ndarray | None = None,
    constraints: ConstraintOptions = ConstraintOptions(),  # noqa: B008 (frozen: safe default)
    options: StepOptions = StepOptions(),  # noqa: B008
) -> StepResult:
    """One constraint-respecting motion step (Algorithm 1, eq. 12-13).

    Parameters
    ----------
    robot : Robot
    positions : ndarray (n, 3)
        Current configuration (m).
    objective : Objective
        ``MinRate()``, ``SparseRate()``, ``Formation(l_n)``, ``Tracking(x_dot_star)``.
    dt : float
        Time step (s).
    A_eq, b_eq : (p, 3n), (p,), optional
        Task equalities ``A_eq x_dot = b_eq`` (contact rows C with 0, CoM rows M with v_cm).
    constraints : ConstraintOptions
    options : StepOptions

    Returns
    -------
    StepResult
        ``status == "ok"`` only when every constraint holds at the new configuration and
        (unless ``options.certify == "off"``) along the straight motion to it.

    Raises
    ------
    InputError
        Bad arguments. A QP backend's failure never raises: it is reported as an
        infeasible step with the reason.
    """
    t_start = time.perf_counter()
    pos, A, b = check_step_args(robot, positions, objective, dt, A_eq, b_eq, options)
    timings = {"setup": 0.0, "constraints": 0.0, "qp": 0.0, "certify": 0.0}
    n, m = robot.n_vertices, robot.n_edges
    x = pos.reshape(-1)
    static = static_for(robot.edges, n)  # robot-static sparsity patterns, cached per graph
    R = static.rigidity(pos)
    data = objective.qp_data(robot, pos, R)
    margin = TOL.step_margin if options.margin is None else float(options.margin)
    activation = 10.0 * margin if options.activation is None else float(options.activation)
    vmax = robot.limits.rate_limit if options.rate_limit is None else float(options.rate_limit)
    has_rate = vmax is not None and math.isfinite(vmax)
    min_angle = robot.limits.min_angle if constraints.min_angle is None else float(constraints.min_angle)
    exhaustive = options.exhaustive or min_angle > 0
    # [R; -R] from R's arrays and the cached pattern (a vstack costs more at this size)
    G_rate = static.rate_rows(R, data.n_extra) if has_rate else sp.csr_matrix((0, 3 * n + data.n_extra))
    cuts = Cuts(3 * n)
    messages: list[str] = []
    free = free_coordinates(A, b)  # coordinates held by contacts: their constraints are not cut
    sig = None
    if options.min_singular_value is not None:
        sig, floor_cut = singular_value_floor(
            pos, robot.edges, R, A, options.min_singular_value, options.keep_singular_value, messages
        )
        if floor_cut is not None:
            cuts.add(*floor_cut, 0.0, 1.0, ["smallest singular value of H"])
    qp = StepQP(data, A, b, G_rate, vmax, options, messages, timings)
    timings["setup"] = time.perf_counter() - t_start

    def finish(status: str, x_dot, p_new, dt_step, rounds, active, min_clear, reason="", involved=()) -> StepResult:
        ok = status == "ok"
        return StepResult(
            status,
            x_dot if ok else np.zeros(3 * n),
            np.asarray(R @ x_dot) if ok else np.zeros(m),
            p_new if ok else pos.copy(),
            float(dt_step),
            rounds,
            active,
            time.perf_counter() - t_start,
            "; ".join([reason, *messages] if reason else messages),
            min_clear,
            reason,
            list(involved),
            sig,
            timings,
        )

    def infeasible(reason: str, involved: list[str], rounds: int) -> StepResult:
        # the one place the step declares infeasibility
        return finish("infeasible", None, None, dt, rounds, [], float("nan"), reason, involved)

    rounds = 0
    dt_cur = float(dt)
    cand = Candidates(robot, pos, constraints, activation, margin, timings)
    certifier = None if options.certify == "off" else sweep_certifier(options.certify)
    last_fail = "rounds did not converge"
    for halving in range(options.max_halvings + 1):
        for _ in range(options.max_rounds):
            # 1. the QP with the current cuts
            sol, solves = qp.round(cuts, x, dt_cur, halving, messages)
            rounds += solves
            if sol.status != "optimal":
                return infeasible(*qp.why_infeasible(sol.status, cuts, x, dt_cur, halving), rounds)
            assert sol.v is not None and sol.slack is not None
            x_dot, slack = sol.v[: 3 * n], sol.slack
            p_new = pos + dt_cur * x_dot.reshape(n, 3)
            # 2. linearise the constraints near their bound, over a window the motion cannot outgrow
            need = max(motion_bounds(pos, p_new, constraints.terrain))
            if not cand.covers(need):
                cand.refresh(need)
                idx = cand.linearise_new(free)
                if idx.size:
                    cs = cand.cs
                    assert cs is not None
                    J = take_rows(cs.jacobian, idx)
                    cuts.add_at(J, cs.values[idx], x, margin, 1.0, [cs.describe(int(i)) for i in idx])
                    # Re-solve only if the solution breaks a new row: adding rows it satisfies
                    # leaves the optimum unchanged.
                    if np.any(cs.values[idx] + dt_cur * (J @ x_dot) < margin - TOL.step_violation):
                        continue
                    slack = np.concatenate([slack, margin - cs.values[idx] - dt_cur * (J @ x_dot)])
            # 3. every constraint at the trial point: the candidates exactly, the rest by the motion bound
            t0 = time.perf_counter()
            assert cand.cs is not None
            J_bad, g_bad, names, g_cand = trial_violations(robot, cand.cs, p_new, constraints, exhaustive)
            timings["constraints"] += time.perf_counter() - t0
            if g_bad.size:
                cuts.add_at(J_bad, g_bad, p_new, margin, 1.0, names)
                continue
            # 4. between steps: certify the straight-line motion
            min_clear = float("nan")
            if options.certify != "off":
                t0 = time.perf_counter()
                verdict = certify_step(robot, pos, x_dot, dt_cur, cand, cuts, constraints, certifier, g_cand, messages)
                timings["certify"] += time.perf_counter() - t0
                if not verdict.ok:
                    last_fail = verdict.failure
                    continue
                dt_cur, p_new, min_clear = verdict.dt, verdict.positions, verdict.min_clearance
            if dt_cur < dt:
                messages.append(f"step shortened to dt = {dt_cur:g} s")
            active = active_names(slack, G_rate.shape[0], m, vmax, cuts.labels, margin)
            return finish("ok", x_dot, p_new, dt_cur, rounds, active, min_clear)
        dt_cur /= 2
        qp.warm = None
    return infeasible(
        f"{last_fail} after {rounds} rounds and {options.max_halvings} halvings of dt", sorted(set(cuts.labels)), rounds
    )
