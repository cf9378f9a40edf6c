"""Benchmark of one Algorithm 1 step (issue 4 item 7, issue 9): larkit vs a plain cvxpy step.

Run: ``.venv/bin/python benchmarks/bench_step.py [--quick]``. Prints, for pyramid34 and
octet lattices of about 1,000 to 10,000 actuators: the median time of one step, rounds,
the same step in a plain cvxpy implementation (ratio), where larkit's time goes, the
log-log slope of time against the number of actuators, peak memory (tracemalloc), and the
median CPU time of consecutive steps (each from the previous result). ``--profile`` prints a
cProfile of one pyramid34 step instead; ``--main-only`` skips the rounds and reuse tables.

The task: contacts ``C x_dot = 0`` on the vertices on the ground, a centre-of-mass velocity
``M x_dot = v_cm``, objective eq. 14, rate limit 0.87 m/s, dt = 0.1 s, started from a
configuration a few steps into the motion (so length constraints are active).
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

import numpy as np
import scipy.sparse as sp

from larkit.constraints import ConstraintOptions, evaluate_constraints
from larkit.kinematics import com_matrix, contact_matrix, rigidity_matrix
from larkit.model import Robot
from larkit.objectives import MinRate, Objective
from larkit.robots import get_robot, octet_lattice
from larkit.step import next_config
from larkit.tolerances import TOL


def plain_cvxpy_step(
    robot: Robot,
    positions: np.ndarray,
    objective: Objective,
    dt: float,
    A_eq: sp.spmatrix,
    b_eq: np.ndarray,
    constraints: ConstraintOptions = ConstraintOptions(),  # noqa: B008
    *,
    margin: float = TOL.step_margin,
    activation: float = 10 * TOL.step_margin,
    rate_limit: float | None = 0.87,
    max_rounds: int = 25,
) -> tuple[np.ndarray | None, int]:
    """The same step written plainly: cvxpy (Clarabel) for every round, every constraint
    evaluated with ``evaluate_constraints`` at each trial point, no certification.

    Returns ``(x_dot or None when infeasible, rounds)``.
    """
    import cvxpy as cp

    n = robot.n_vertices
    N = 3 * n
    x = positions.reshape(-1)
    R = rigidity_matrix(positions, robot.edges)
    data = objective.qp_data(robot, positions, R)
    v = cp.Variable(data.n_vars)
    xd = v[:N]
    base = [A_eq @ xd == b_eq]
    if rate_limit is not None:
        base.append(cp.abs(R @ xd) <= rate_limit)
    if data.G_extra is not None:
        base.append(data.G_extra @ v <= data.h_extra)
    cost = 0.5 * cp.quad_form(v, cp.psd_wrap(data.P)) + data.q @ v
    A = sp.csr_matrix(A_eq)
    single = np.flatnonzero(np.diff(A.indptr) == 1)
    held = np.zeros(N, bool)
    held[A.indices[A.indptr[single[b_eq[single] == 0]]]] = True

    def movable(J: sp.csr_matrix) -> np.ndarray:
        return np.flatnonzero((abs(J) @ (~held).astype(float)) > 0)

    Js, cs = [], []
    cs0 = evaluate_constraints(robot, positions, constraints, within=activation)
    keep = movable(cs0.jacobian)
    if keep.size:
        J = cs0.jacobian[keep]
        Js.append(J)
        cs.append(margin - cs0.values[keep] + J @ x)
    for rounds in range(1, max_rounds + 1):
        cons = list(base)
        if Js:
            J = sp.vstack(Js, format="csr")
            cons.append(dt * (J @ xd) >= np.concatenate(cs) - J @ x)
        prob = cp.Problem(cp.Minimize(cost), cons)
        prob.solve(solver=cp.CLARABEL)
        if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return None, rounds
        x_dot = np.asarray(xd.value)
        p_new = positions + dt * x_dot.reshape(n, 3)
        bad = evaluate_constraints(robot, p_new, constraints, within=-1e-12)
        if len(bad) == 0:
            return x_dot, rounds
        J = bad.jacobian
        Js.append(J)
        cs.append(margin - bad.values + J @ p_new.reshape(-1))
    return None, max_rounds


def task(robot: Robot, v_cm=(0.2, 0.0, 0.0)) -> tuple[sp.csr_matrix, np.ndarray]:
    """Contacts on the ground vertices (xyz held) and a centre-of-mass velocity."""
    ground = np.flatnonzero(robot.positions[:, 2] < 1e-9)
    C = contact_matrix(robot.n_vertices, ground, "xyz")
    M = com_matrix(robot.masses)
    return sp.vstack([C, M], format="csr"), np.concatenate([np.zeros(C.shape[0]), v_cm])


def warm_configuration(robot: Robot, A: sp.csr_matrix, b: np.ndarray, steps: int, dt: float) -> np.ndarray:
    pos = robot.positions.copy()
    for _ in range(steps):
        res = next_config(robot, pos, MinRate(), dt, A_eq=A, b_eq=b)
        if not res.ok:
            break
        pos = res.positions
    return pos


def median_time(fn, repeats: int) -> tuple[float, float, object]:
    """Median wall and process-CPU seconds (CPU time is the steadier figure on a shared machine)."""
    ts, cs, out = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return float(np.median(ts)), float(np.median(cs)), out


def rounds_table(steps: int = 40) -> None:
    """Rounds per step over a run in which length constraints are active, by activation distance."""
    from larkit.kinematics import lengths
    from larkit.step import StepOptions

    base = get_robot("pyramid34")
    rng = np.random.default_rng(0)
    start = base.positions.copy()
    up = start[:, 2] > 1e-9
    start[up] += 0.04 * rng.normal(size=(int(up.sum()), 3))
    start[up, 2] = np.maximum(start[up, 2], 0.05)
    robot = base.with_limits(max_length=float(lengths(start, base.edges).max()) + 0.02)
    A, b = task(robot, v_cm=(0.15, 0.05, 0.0))
    print(
        f"\nrounds per step: pyramid34 (perturbed start, max_length = longest + 2 cm), v_cm = (0.15, 0.05, 0), "
        f"dt = 0.1 s, up to {steps} steps"
    )
    print(
        f"{'activation (m)':>15} {'ok steps':>8} {'mean rounds':>11} {'max':>4} {'active/step':>11} {'cpu ms/step':>11}"
    )
    for act in (0.0, 1e-3, 1e-2, 5e-2):
        pos, rounds, active, cpu, ok = start.copy(), [], [], [], 0
        for _ in range(steps):
            c0 = time.process_time()
            res = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(activation=act))
            cpu.append(time.process_time() - c0)
            rounds.append(res.rounds)
            if not res.ok:
                break
            ok += 1
            active.append(len(res.active))
            pos = res.positions
        print(
            f"{act:>15g} {ok:>8} {np.mean(rounds):>11.2f} {max(rounds):>4} {np.mean(active):>11.1f} "
            f"{np.median(cpu) * 1e3:>11.2f}"
        )


def reuse_table(sizes) -> None:
    """Consecutive steps with and without a FactorCache (previous factor preconditions CG)."""
    from larkit.step import FactorCache, StepOptions

    print("\nconsecutive steps (8 after a warm-up), median CPU ms per step: factorising every step vs FactorCache")
    print(f"{'robot':>14} {'m':>6} {'refactor':>9} {'cached':>7} {'cg it/step':>10} {'max |dx|':>9}")
    for nx, ny, nz in sizes:
        robot = octet_lattice(nx, ny, nz)
        A, b = task(robot)
        cache = FactorCache()
        pos = robot.positions.copy()
        next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(factor_cache=cache))
        plain_t, cached_t, diff = [], [], 0.0
        it0 = cache.stats["cg_iterations"]
        for _ in range(8):
            c0 = time.process_time()
            plain = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
            c1 = time.process_time()
            cached = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(factor_cache=cache))
            c2 = time.process_time()
            plain_t.append(c1 - c0)
            cached_t.append(c2 - c1)
            diff = max(diff, float(np.max(np.abs(plain.x_dot - cached.x_dot))))
            if not plain.ok:
                break
            pos = plain.positions
        its = (cache.stats["cg_iterations"] - it0) / len(cached_t)
        print(
            f"{robot.name:>14} {robot.n_edges:>6} {np.median(plain_t) * 1e3:>9.1f} {np.median(cached_t) * 1e3:>7.1f} "
            f"{its:>10.1f} {diff:>9.1e}",
            flush=True,
        )


def consecutive_cpu(robot: Robot, A: sp.csr_matrix, b: np.ndarray, pos: np.ndarray, steps: int, dt: float) -> float:
    """Median CPU seconds of ``steps`` consecutive steps from ``pos`` (each from the last one's
    result): unlike repeating one step, caches keyed on the configuration are exercised as in a
    simulation."""
    cs = []
    for _ in range(steps):
        c0 = time.process_time()
        res = next_config(robot, pos, MinRate(), dt, A_eq=A, b_eq=b)
        cs.append(time.process_time() - c0)
        if not res.ok:
            break
        pos = res.positions
    return float(np.median(cs))


def profile_step(name: str = "pyramid34", repeats: int = 300, top: int = 25) -> None:
    """cProfile of ``repeats`` repetitions of one step: where the time goes (per step, ms)."""
    import cProfile
    import pstats

    robot = get_robot(name) if name == "pyramid34" else octet_lattice(*(int(v) for v in name.split("-")[1].split("x")))
    A, b = task(robot)
    pos = warm_configuration(robot, A, b, 5, 0.1)
    for _ in range(20):
        next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
    cs = []
    for _ in range(repeats):
        c0 = time.process_time()
        next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
        cs.append(time.process_time() - c0)
    print(f"\nprofile of one step of {name}: median CPU {np.median(cs) * 1e3:.2f} ms without the profiler")
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(repeats):
        next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
    pr.disable()
    st = pstats.Stats(pr)
    rows = []
    for (file, line, fn), (_cc, nc, tt, ct, _) in st.stats.items():  # type: ignore[attr-defined]
        short = file.split("site-packages/")[-1].split("src/")[-1]
        rows.append((ct / repeats * 1e3, tt / repeats * 1e3, nc / repeats, f"{short}:{line}({fn})"))
    print(f"{'cum ms':>8} {'self ms':>8} {'calls':>6}  function (per step, under the profiler)")
    for ct, tt, nc, where in sorted(rows, reverse=True)[:top]:
        print(f"{ct:>8.3f} {tt:>8.3f} {nc:>6.0f}  {where}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller lattices, fewer repeats")
    ap.add_argument("--profile", action="store_true", help="only the profile of one pyramid34 step")
    ap.add_argument("--main-only", action="store_true", help="only the main table (no rounds / reuse tables)")
    args = ap.parse_args()
    if args.profile:
        profile_step()
        return
    dt = 0.1
    cases = [("pyramid34", get_robot("pyramid34"))]
    sizes = [(3, 3, 3), (4, 4, 3), (5, 5, 4)] if args.quick else [(3, 3, 3), (4, 4, 4), (5, 5, 5), (6, 6, 6), (8, 7, 7)]
    for nx, ny, nz in sizes:
        cases.append((f"octet-{nx}x{ny}x{nz}", octet_lattice(nx, ny, nz)))
    rows = []
    print(
        f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    )
    print(
        f"{'robot':>14} {'m':>6} {'3n':>6} {'wall ms':>8} {'cpu ms':>7} {'rounds':>6} {'cvxpy ms':>9} {'ratio':>6} "
        f"{'constr':>7} {'qp':>6} {'cert':>6} {'setup':>6} {'peak MB':>8} {'|dx| cvxpy':>10} {'consec cpu':>10}"
    )
    for name, robot in cases:
        A, b = task(robot)
        pos = warm_configuration(robot, A, b, 5, dt)
        reps = 21 if robot.n_edges < 2000 else (7 if robot.n_edges < 6000 else 5)
        if args.quick:
            reps = max(3, reps // 3)
        next_config(robot, pos, MinRate(), dt, A_eq=A, b_eq=b)  # warm caches
        results = []

        def one(r=robot, p=pos, A=A, b=b, results=results):
            out = next_config(r, p, MinRate(), dt, A_eq=A, b_eq=b)
            results.append(out)
            return out

        t_lar, c_lar, res = median_time(one, reps)
        # where the time goes: median over the repeats of each part (wall ms)
        tm = {k: float(np.median([x.timings[k] for x in results])) for k in res.timings}
        tracemalloc.start()
        next_config(robot, pos, MinRate(), dt, A_eq=A, b_eq=b)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        cv_reps = 3 if robot.n_edges < 6000 else 1
        t_cv, _, (xd_cv, _) = median_time(
            lambda r=robot, p=pos, A=A, b=b: plain_cvxpy_step(r, p, MinRate(), dt, A, b), cv_reps
        )
        diff = float(np.max(np.abs(xd_cv - res.x_dot))) if xd_cv is not None and res.ok else float("nan")
        c_seq = consecutive_cpu(robot, A, b, pos, 8 if robot.n_edges < 6000 else 5, dt)
        rows.append((robot.n_edges, c_lar))
        print(  # the ratio is of wall times, both measured in this run under the same load
            f"{name:>14} {robot.n_edges:>6} {3 * robot.n_vertices:>6} {t_lar * 1e3:>8.2f} {c_lar * 1e3:>7.2f} "
            f"{res.rounds:>6} {t_cv * 1e3:>9.1f} {t_cv / t_lar:>6.1f} {tm['constraints'] * 1e3:>7.2f} "
            f"{tm['qp'] * 1e3:>6.2f} {tm['certify'] * 1e3:>6.2f} {tm['setup'] * 1e3:>6.2f} {peak:>8.1f} {diff:>10.1e} "
            f"{c_seq * 1e3:>10.2f}",
            flush=True,
        )
    m = np.array([r[0] for r in rows[1:]], float)
    t = np.array([r[1] for r in rows[1:]])
    slope = np.polyfit(np.log(m), np.log(t), 1)[0]
    print(f"log-log slope of larkit step CPU time vs actuators over {len(m)} lattices: {slope:.2f}")
    if args.main_only:
        return
    rounds_table()
    reuse_table([(4, 4, 4), (6, 6, 6)] if args.quick else [(4, 4, 4), (6, 6, 6), (8, 7, 7)])
    print(f"peak RSS of the whole run: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
