r"""Algorithm 1 (NextConfig) of the paper: one constraint-respecting motion step.

Solves the DesiredMotion QP (eq. 13) with the task's equalities ``A_eq x_dot = b_eq``,
actuator rate limits ``|R x_dot| <= v_max`` and linearised constraints (eq. 12) in the
margin form ``g(y) + grad g(y) . (x + t dt x_dot - y) >= margin``, takes the step, checks
every constraint at the new configuration, adds the violated ones, and repeats; then
certifies the straight-line motion between the two configurations. See
``docs/algorithm1.md`` for the algorithm as implemented and where it departs from the
paper.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintKind, ConstraintOptions, ConstraintSet, evaluate_constraints
from ..errors import InputError, SolverError
from ..model import Robot
from ..qp import QPProblem, solve_qp
from ..qp.schur import SchurQP
from ..tolerances import TOL
from .certify import certify_segment, motion_bounds
from .local import evaluate_subset
from .sigma import held_rows, sigma_min, sigma_min_gradient
from .structure import static_for
from .types import (
    FactorCache,
    StepOptions,
    StepResult,
    _check_args,
    _Cuts,
    _key,
    _sub,
    _sweep_certifier,
    take_rows,
)

if TYPE_CHECKING:
    from ..objectives import Objective

__all__ = ["FactorCache", "StepOptions", "StepResult", "next_config"]

#: A constraint value below ``-_VIOLATION`` at a trial point counts as violated (m or rad):
#: round-off only, so a contact vertex at z = 0 moving by 1e-17 m is not a violation.
_VIOLATION = 1e-12

_CLASS_KIND = {
    "min_length": ConstraintKind.MIN_LENGTH,
    "max_length": ConstraintKind.MAX_LENGTH,
    "clearance": ConstraintKind.CLEARANCE,
    "ground": ConstraintKind.GROUND,
    "angle": ConstraintKind.ANGLE,
    "obstacle": ConstraintKind.OBSTACLE,
}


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
    pos, A, b = _check_args(robot, positions, objective, dt, A_eq, b_eq, options)
    timings = {"setup": 0.0, "constraints": 0.0, "qp": 0.0, "certify": 0.0}
    n, m = robot.n_vertices, robot.n_edges
    N = 3 * n
    x = pos.reshape(-1)
    static = static_for(robot.edges, n)  # robot-static sparsity patterns, cached per graph
    R = static.rigidity(pos)
    data = objective.qp_data(robot, pos, R)
    ne = data.n_extra
    margin = TOL.step_margin if options.margin is None else float(options.margin)
    activation = 10.0 * margin if options.activation is None else float(options.activation)
    vmax = robot.limits.rate_limit if options.rate_limit is None else float(options.rate_limit)
    has_rate = vmax is not None and math.isfinite(vmax)
    terrain = constraints.terrain
    min_angle = robot.limits.min_angle if constraints.min_angle is None else float(constraints.min_angle)
    exhaustive = options.exhaustive or min_angle > 0
    A_full = sp.hstack([A, sp.csr_matrix((A.shape[0], ne))], format="csr") if ne else A
    # [R; -R] from R's arrays and the cached pattern (a vstack costs more at this size)
    G_rate = static.rate_rows(R, ne) if has_rate else sp.csr_matrix((0, N + ne))
    h_rate = np.full(G_rate.shape[0], vmax if has_rate else 0.0)
    rate_keys = np.arange(G_rate.shape[0])
    cuts = _Cuts(N)
    messages: list[str] = []
    # Coordinates held fixed by single-entry equality rows (contacts): a constraint that depends
    # only on them cannot change in this step, so it is never linearised (its margin could not
    # be restored, e.g. the ground under a contact vertex).
    free = np.ones(N)
    single = np.flatnonzero(np.diff(A.indptr) == 1)
    held = single[b[single] == 0]
    free[A.indices[A.indptr[held]]] = 0.0

    def movable(J: sp.csr_matrix) -> np.ndarray:
        # rows with a nonzero entry in a free column (abs(J) @ free > 0, without the sparse copies)
        hit = (J.data != 0) & (free[J.indices] > 0)
        rows = np.repeat(np.arange(J.shape[0]), np.diff(J.indptr))
        return np.unique(rows[hit])

    sig = None
    if options.min_singular_value is not None:
        H = sp.vstack([R, held_rows(A, N)], format="csr")
        sig, u, v = sigma_min(H)
        if sig < options.min_singular_value:
            messages.append(
                f"sigma_min(H) = {sig:.3g} is below {options.min_singular_value:g}: the framework is close to "
                "losing infinitesimal rigidity"
            )
        if options.keep_singular_value:
            g = sigma_min_gradient(pos, robot.edges, u, v)
            cuts.add(
                sp.csr_matrix(g[None, :]),
                np.array([options.min_singular_value - sig + g @ x]),
                0.0,
                1.0,
                ["smallest singular value of H"],
            )

    fast = None
    if options.backend == "fast" and data.simple:
        try:
            fast = SchurQP(data.P, data.q, A_full, b, cache=options.factor_cache)
        except np.linalg.LinAlgError:
            messages.append("KKT matrix singular (dependent equalities?): general backend used")
    general = options.fallback_backend if options.backend == "fast" else options.backend
    timings["setup"] = time.perf_counter() - t_start

    def infeasible(reason: str, involved: list[str], rounds: int) -> StepResult:
        return StepResult(
            "infeasible",
            np.zeros(N),
            np.zeros(m),
            pos.copy(),
            float(dt),
            rounds,
            [],
            time.perf_counter() - t_start,
            "; ".join([reason, *messages]),
            float("nan"),
            reason,
            involved,
            sig,
            timings,
        )

    warm: dict[int, float] | None = None
    state = {"relaxed": False}

    def solve(dt_cur: float, salt: int, with_rate: bool = True) -> tuple[str, np.ndarray | None, np.ndarray | None]:
        nonlocal warm
        t0 = time.perf_counter()
        if cuts.count == 0 and with_rate:
            G, h, n_cut = G_rate, h_rate, 0
        else:
            Gc, hc = cuts.rows(x, dt_cur, state["relaxed"], ne)
            parts = [G_rate] if with_rate else []
            hparts = [h_rate] if with_rate else []
            G = sp.vstack([*parts, Gc], format="csr")
            h = np.concatenate([*hparts, hc])
            n_cut = Gc.shape[0]
        out = None
        if fast is not None and with_rate:
            keys = np.concatenate([rate_keys, 10**9 * (salt + 1) + np.arange(n_cut)]) if n_cut else rate_keys
            out = fast.solve(G, h, keys=keys, warm=warm, tol=options.tol)
            if out is not None:
                warm = out[2]
                timings["qp"] += time.perf_counter() - t0
                return "optimal", out[0], G @ out[0] - h
        if data.G_extra is not None:
            G2 = sp.vstack([data.G_extra, G], format="csr")
            h2 = np.concatenate([data.h_extra if data.h_extra is not None else np.zeros(0), h])
        else:
            G2, h2 = G, h
        try:
            res = solve_qp(QPProblem(data.P, data.q, A_full, b, G2, h2), general, tol=options.tol)
        except SolverError as exc:
            timings["qp"] += time.perf_counter() - t0
            return f"solver failure: {exc}", None, None
        timings["qp"] += time.perf_counter() - t0
        if not res.ok:
            return "infeasible", None, None
        return "optimal", res.x, G @ res.x - h  # type: ignore[operator]

    def evaluate(p: np.ndarray, within: float) -> ConstraintSet:
        t0 = time.perf_counter()
        cs = evaluate_constraints(robot, p, constraints, within=within)
        timings["constraints"] += time.perf_counter() - t0
        return cs

    rounds = 0
    dt_cur = float(dt)
    cand: ConstraintSet | None = None
    W = activation
    linearised: set[tuple] = set()
    certifier = _sweep_certifier() if options.certify in ("auto", "sweep") else None
    if options.certify == "sweep" and certifier is None:
        raise InputError("StepOptions.certify='sweep': larkit.constraints.sweep is not available")
    last_fail = "rounds did not converge"
    for halving in range(options.max_halvings + 1):
        for _ in range(options.max_rounds):
            rounds += 1
            status, v_full, slack = solve(dt_cur, halving)
            if status == "infeasible" and not state["relaxed"] and cuts.count:
                state["relaxed"] = True  # margins cannot all be kept: ask only for g >= 0
                messages.append("margins relaxed to 0 to find a feasible step")
                rounds += 1
                status, v_full, slack = solve(dt_cur, halving)
            if status != "optimal":
                involved = sorted(set(cuts.labels))
                if status.startswith("solver failure"):
                    return infeasible(status, involved, rounds)
                reason = "no motion satisfies the equalities and the linearised constraints"
                if has_rate and solve(dt_cur, halving, with_rate=False)[0] == "optimal":
                    reason = f"the actuator rate limit |L_dot| <= {vmax:g} m/s cannot be met with the other constraints"
                    if "smallest singular value of H" in involved:  # name the floor: it is usually the cause
                        reason += f" (among them the floor sigma_min(H) >= {options.min_singular_value:g})"
                    involved.append("actuator rate limits")
                if A.shape[0]:
                    involved.append(f"task equalities A_eq ({A.shape[0]} rows)")
                return infeasible(reason, involved, rounds)
            assert v_full is not None and slack is not None
            x_dot = v_full[:N]
            p_new = pos + dt_cur * x_dot.reshape(n, 3)
            rel, gmove = motion_bounds(pos, p_new, terrain)
            need = max(rel, gmove)
            if constraints.obstacles:  # obstacles stand still: a joint's own motion bounds the change
                need = max(need, float(np.max(np.linalg.norm(p_new - pos, axis=1), initial=0.0)))
            if cand is None or need >= W - activation:
                W = activation + 1.5 * need + margin
                cand = evaluate(pos, W)
                near = np.flatnonzero(cand.values < activation)
                near = near[movable(take_rows(cand.jacobian, near))]
                new = [i for i in near if _key(cand, int(i)) not in linearised]
                if new:
                    idx = np.asarray(new)
                    linearised.update(_key(cand, int(i)) for i in idx)
                    J = take_rows(cand.jacobian, idx)
                    cuts.add(J, -cand.values[idx] + J @ x, margin, 1.0, [cand.describe(int(i)) for i in idx])
                    # Re-solve only if the solution breaks a new row: adding rows it satisfies
                    # leaves the optimum unchanged.
                    if np.any(cand.values[idx] + dt_cur * (J @ x_dot) < margin - 1e-12):
                        continue
                    slack = np.concatenate([slack, margin - cand.values[idx] - dt_cur * (J @ x_dot)])
            # Every constraint at the trial point: the candidates exactly, the rest by the motion bound.
            t0 = time.perf_counter()
            if exhaustive:
                cs_new = evaluate_constraints(robot, p_new, constraints, within=-_VIOLATION)
                bad, J_new, g_new, labels_src = np.arange(len(cs_new)), cs_new.jacobian, cs_new.values, cs_new
            else:
                g_all, J_all = evaluate_subset(robot, cand, p_new, terrain, constraints.obstacles)
                bad = np.flatnonzero(g_all < -_VIOLATION)
                J_new, g_new, labels_src = take_rows(J_all, bad), g_all[bad], cand
                bad_labels = bad
            timings["constraints"] += time.perf_counter() - t0
            if len(bad):
                lab = labels_src.describe
                names = [lab(int(i)) for i in (bad if exhaustive else bad_labels)]
                xn = p_new.reshape(-1)
                cuts.add(J_new, -g_new + J_new @ xn, margin, 1.0, names)
                continue
            # Between steps: certify the straight-line motion.
            t0 = time.perf_counter()
            min_clear = float("nan")
            if options.certify == "off":
                cert_ok = True
            elif certifier is not None:
                res = certifier(robot, pos, p_new, constraints)
                cert_ok = bool(res.ok)
                if np.isfinite(res.min_clearance):
                    min_clear = float(res.min_clearance) + robot.limits.diameter
                if not cert_ok:
                    last_fail = "motion between steps not certified: " + "; ".join(res.failures[:3])
                    added = False
                    for cb in res.classes.values():
                        kind = _CLASS_KIND.get(cb.name)
                        if cb.certified or kind is None or kind is ConstraintKind.ANGLE:
                            continue
                        mem = np.asarray(cb.members, dtype=np.int64)
                        hit = np.flatnonzero(
                            (cand.kind == int(kind)) & np.all(cand.members[:, : mem.size] == mem, axis=1)
                        )
                        if hit.size:
                            t = float(cb.t)
                            y = pos + t * dt_cur * x_dot.reshape(n, 3)
                            gi, Ji = evaluate_subset(robot, _sub(cand, hit[:1]), y, terrain, constraints.obstacles)
                            cuts.add(Ji, -gi + Ji @ y.reshape(-1), margin, max(t, 1e-3), [cand.describe(int(hit[0]))])
                            added = True
                    if not added and res.t_safe > 0.1:
                        # [0, t_safe] is certified: take the shortened step.
                        dt_cur *= 0.99 * float(res.t_safe)
                        p_new = pos + dt_cur * x_dot.reshape(n, 3)
                        messages.append(f"step shortened to the certified part of the motion ({res.t_safe:.3f})")
                        cert_ok = True
            else:
                cert = certify_segment(
                    robot,
                    pos,
                    p_new,
                    cand,
                    within=W,
                    terrain=terrain,
                    ground=constraints.ground,
                    clearance=constraints.clearance,
                    values1=None if exhaustive else g_all,
                    obstacles=constraints.obstacles,
                )
                cert_ok = cert.ok
                min_clear = cert.min_distance
                if not cert_ok:
                    last_fail = "motion between steps not certified"
                    # Take the failing rows out of the current candidate set before it may be
                    # widened: their indices refer to it, not to the rebuilt one.
                    failing = [
                        (_sub(cand, np.array([i])), cand.describe(int(i)), float(t))
                        for i, t in zip(cert.failing, cert.worst_t, strict=True)
                    ]
                    if cert.uncovered:
                        W = 2 * W
                        cand = evaluate(pos, W)
                    for sub, label, t in failing:
                        y = pos + t * dt_cur * x_dot.reshape(n, 3)
                        gi, Ji = evaluate_subset(robot, sub, y, terrain, constraints.obstacles)
                        cuts.add(Ji, -gi + Ji @ y.reshape(-1), margin, max(t, 1e-3), [label])
            timings["certify"] += time.perf_counter() - t0
            if not cert_ok:
                continue
            active_rows = np.flatnonzero(slack >= -1e-7 * max(1.0, margin * 1e3))
            names = []
            nr = G_rate.shape[0]
            for r in active_rows:
                if r < nr:
                    names.append(f"rate limit actuator {int(r) % m} ({'+' if r < m else '-'}{vmax:g} m/s)")
                else:
                    names.append(cuts.labels[int(r) - nr])
            if dt_cur < dt:
                messages.append(f"step shortened to dt = {dt_cur:g} s")
            return StepResult(
                "ok",
                x_dot,
                np.asarray(R @ x_dot),
                p_new,
                dt_cur,
                rounds,
                sorted(set(names)),
                time.perf_counter() - t_start,
                "; ".join(messages),
                min_clear,
                "",
                [],
                sig,
                timings,
            )
        dt_cur /= 2
        warm = None
    return infeasible(
        f"{last_fail} after {rounds} rounds and {options.max_halvings} halvings of dt", sorted(set(cuts.labels)), rounds
    )
