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
from ..constraints.forces import with_held_contacts
from ..model import Robot
from ..tolerances import TOL
from .certify import certify_step, end_rate_excess, motion_bounds, sweep_certifier
from .cuts import Candidates, Cuts, active_names, free_coordinates, take_rows, trial_violations
from .infeasibility import confirm_infeasible
from .rounds import StepQP
from .sigma import held_rows, sigma_cuts, singular_value_floor
from .sigma_gram import weyl_bound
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
        Bad arguments. A QP backend's failure never raises: an "infeasible" answer is
        confirmed by a second method (``step/infeasibility.py``) and reported as
        ``"infeasible"`` when confirmed, ``"solver_failure"`` (both answers) when not.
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
    # Force rows (and angle rows) are re-evaluated in full at every trial point: evaluate_subset has no statics.
    exhaustive = options.exhaustive or min_angle > 0 or constraints.forces is not None
    # [R; -R] from R's arrays and the cached pattern (a vstack costs more at this size)
    G_rate = static.rate_rows(R, data.n_extra) if has_rate else sp.csr_matrix((0, 3 * n + data.n_extra))
    cuts = Cuts(3 * n)
    messages: list[str] = []
    free = free_coordinates(A, b)  # coordinates held by contacts: their constraints are not cut
    if constraints.forces is not None and constraints.forces.contacts is None:
        constraints = with_held_contacts(constraints, free)  # the statics pins what the step holds
    sig = sig_R = None
    # A sigma far above its floor (outside the cluster cap) gets its cut lazily: added only
    # when a QP solution breaks it. The optimum of a convex QP that meets a row is the
    # optimum with the row, so this is the eager step's answer without the general QP
    # backend that any inequality row costs (issue 21: the guard's price per step).
    lazy: list[tuple[sp.csr_matrix, np.ndarray, str]] = []
    held = held_rows(A, 3 * n)
    floor = options.min_singular_value
    if floor is not None and options.keep_singular_value:
        # the sound guard (issue 21): sigma(H) and the robot's own sigma(R), cut at the start
        # and re-cut at every trial point where either is below the floor
        sig, sig_R, sig_cuts = sigma_cuts(pos, robot.edges, R, held, floor)
        for J_s, c_s, label in sig_cuts:
            if _lazy(label, sig, sig_R, TOL.sigma_cluster * floor):
                lazy.append((J_s, c_s, label))
            else:
                cuts.add(J_s, c_s, 0.0, 1.0, [label])
    elif floor is not None:
        sig, _ = singular_value_floor(pos, robot.edges, R, A, floor, False, messages)
    qp = StepQP(data, A, b, G_rate, vmax, options, messages, timings)
    timings["setup"] = time.perf_counter() - t_start

    rounds = 0
    dt_cur = float(dt)
    cand = Candidates(robot, pos, constraints, activation, margin, timings)
    certifier = None if options.certify == "off" else sweep_certifier(options.certify)
    last_fail = "rounds did not converge"
    failure: tuple[str, list[str]] | None = None  # (reason, involved) of an infeasible round
    for halving in range(options.max_halvings + 1):
        for _ in range(options.max_rounds):
            # 1. the QP with the current cuts
            sol, solves = qp.round(cuts, x, dt_cur, halving, messages)
            rounds += solves
            if sol.status != "optimal":
                # A solver failure is not infeasibility: a second method must confirm it.
                assert qp.last_problem is not None  # only the general backend answers other than "optimal"
                conf = confirm_infeasible(qp.last_problem, sol.status)
                if not conf.infeasible:
                    return _result(
                        "solver_failure", pos, R, None, dt, rounds, [], np.nan, messages, sig, timings, t_start,
                        conf.describe(), sorted(set(cuts.labels)),
                    )  # fmt: skip
                messages.append(f"{sol.status}: infeasibility confirmed by the phase-1 LP ({conf.second})")
                failure = qp.why_infeasible("infeasible", cuts, x, dt_cur, halving)
                break
            assert sol.v is not None and sol.slack is not None
            x_dot, slack = sol.v[: 3 * n], sol.slack
            p_new = pos + dt_cur * x_dot.reshape(n, 3)
            if lazy and (broken := _broken(lazy, p_new)):
                for J_s, c_s, label in broken:
                    cuts.add(J_s, c_s, 0.0, 1.0, [label])
                lazy = [cut for cut in lazy if all(cut is not b for b in broken)]
                continue
            # 2. linearise the constraints near their bound, over a window the motion cannot outgrow
            need = max(motion_bounds(pos, p_new, constraints.terrain))
            if constraints.obstacles:  # obstacles stand still: a joint's own motion bounds the change
                need = max(need, float(np.max(np.linalg.norm(p_new - pos, axis=1), initial=0.0)))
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
            # The rate limit along the straight line, not only at its start (eq. 5 is linear in
            # x_dot): rows whose actuator is too fast at the end are tightened by the excess.
            if qp.has_rate:
                over = end_rate_excess(pos, p_new, robot.edges, float(vmax), dt_cur)  # type: ignore[arg-type]
                if over is not None:
                    qp.tighten_rates(*over, messages)
                    continue
            if floor is not None and options.keep_singular_value:
                t0 = time.perf_counter()
                R_new = static.rigidity(p_new)
                low: list[tuple[sp.csr_matrix, np.ndarray, str]] = []
                # Weyl: no sigma moved by more than ||R_new - R||_2; compute them only when
                # that bound cannot prove both still above the floor
                if not _far_above(sig, sig_R, weyl_bound(R, R_new), floor):
                    _, _, low = sigma_cuts(p_new, robot.edges, R_new, held, floor, "below")
                timings["constraints"] += time.perf_counter() - t0
                if low:  # the linearisation overshot: cut again where it landed
                    for J_s, c_s, label in low:
                        cuts.add(J_s, c_s, 0.0, 1.0, [label])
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
            return _result(
                "ok", p_new, R, x_dot, dt_cur, rounds, active, min_clear, messages, sig, timings, t_start, sig_R=sig_R
            )
        if failure is not None:
            break
        dt_cur /= 2
        qp.warm = None
        qp.reset_rates()  # the end-of-step excess shrinks with dt: start again from the limit
    if failure is None:
        reason = f"{last_fail} after {rounds} rounds and {options.max_halvings} halvings of dt"
        failure = (reason, sorted(set(cuts.labels)))
    # the one place the step declares infeasibility
    return _result(
        "infeasible", pos, R, None, dt, rounds, [], np.nan, messages, sig, timings, t_start, *failure, sig_R=sig_R
    )


def _lazy(label: str, sig_H: float, sig_R: float, cap: float) -> bool:
    """Whether the start's sigma cut ``label`` may wait for a solution that breaks it: its
    sigma is outside the cluster cap (one cut only, far from the floor)."""
    s = sig_R if label.startswith("rigidity") else sig_H
    return bool(s >= cap)


def _broken(
    lazy: list[tuple[sp.csr_matrix, np.ndarray, str]], p_new: np.ndarray
) -> list[tuple[sp.csr_matrix, np.ndarray, str]]:
    """The lazy cuts ``J x' >= c`` that the trial point ``p_new`` (n, 3) breaks."""
    x_new = p_new.reshape(-1)
    return [cut for cut in lazy if float((cut[0] @ x_new)[0]) < float(cut[1][0]) - TOL.step_violation]


def _far_above(sig_H: float | None, sig_R: float | None, moved: float, floor: float) -> bool:
    """Both guarded sigmas provably at or above ``floor`` after moving by at most ``moved``
    (sigma(H) is NaN without held rows: only sigma(R) is guarded then)."""
    assert sig_R is not None
    ok_H = sig_H is None or math.isnan(sig_H) or sig_H - moved >= floor
    return ok_H and sig_R - moved >= floor


def _result(
    status: str,
    positions: np.ndarray,
    R: sp.csr_matrix,
    x_dot: np.ndarray | None,
    dt: float,
    rounds: int,
    active: list[str],
    min_clearance: float,
    messages: list[str],
    sig: float | None,
    timings: dict,
    t_start: float,
    reason: str = "",
    involved: list[str] | None = None,
    *,
    sig_R: float | None = None,
) -> StepResult:
    """The :class:`StepResult`: for an infeasible step, zero velocities and the start
    ``positions`` (n, 3) unchanged; for an ok one, ``L_dot = R x_dot`` (eq. 5)."""
    ok = status == "ok"
    N, m = R.shape[1], R.shape[0]
    return StepResult(
        status,
        x_dot if ok and x_dot is not None else np.zeros(N),
        np.asarray(R @ x_dot) if ok else np.zeros(m),
        positions if ok else positions.copy(),
        float(dt),
        rounds,
        active,
        time.perf_counter() - t_start,
        "; ".join([reason, *messages] if reason else messages),
        min_clearance,
        reason,
        list(involved or []),
        sig,
        timings,
        sig_R,
    )
