"""QP backends on the motion step's shapes (issue 4 item 4): which solver backs ``solve_qp``.

Run: ``.venv/bin/python benchmarks/bench_qp_backends.py [--quick]``.

Problem (as measured in the issue): objective ``||R x_dot||^2 + eps ||x_dot||^2`` of a real
robot (pyramid34, octet lattices), 9 equality rows (two vertices held in x, y, z and the
centre-of-mass velocity), ``m/2`` inequality rows ``R_k x_dot <= h_k`` of which about 40%
are active at the optimum. Each timing is a cold set-up plus solve (median of repeats),
wall and process CPU time; ``err`` is the largest difference from Clarabel's solution.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp

from larkit.errors import SolverError
from larkit.kinematics import com_matrix, contact_matrix, rigidity_matrix
from larkit.model import Robot
from larkit.objectives import MinRate
from larkit.qp import QPProblem, solve_qp
from larkit.robots import get_robot, octet_lattice


def step_shaped_qp(robot: Robot, seed: int = 0) -> QPProblem:
    rng = np.random.default_rng(seed)
    pos = robot.positions + 0.02 * rng.normal(size=robot.positions.shape)
    R = rigidity_matrix(pos, robot.edges)
    data = MinRate().qp_data(robot, pos, R)
    C = contact_matrix(robot.n_vertices, np.array([0, 1]), "xyz")
    A = sp.vstack([C, com_matrix(robot.masses)], format="csr")
    b = np.concatenate([np.zeros(6), [0.2, 0.1, 0.05]])
    x_u = solve_qp(QPProblem(data.P, data.q, A, b), "clarabel").x
    rows = rng.choice(robot.n_edges, robot.n_edges // 2, replace=False)
    sign = np.sign(R[rows] @ x_u)
    sign[sign == 0] = 1.0
    G = sp.diags(sign) @ R[rows]
    val = G @ x_u  # >= 0
    # cut about 40% of the rows below their unconstrained value: those become active
    cut = rng.random(rows.size) < 0.45
    h = np.where(cut, 0.5 * val, val + 0.05)
    return QPProblem(data.P, data.q, A, b, sp.csr_matrix(G), h)


def timed(prob: QPProblem, backend: str, repeats: int):
    walls, cpus, res = [], [], None
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        res = solve_qp(prob, backend)
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return float(np.median(walls)), float(np.median(cpus)), res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    robots = [get_robot("pyramid34"), octet_lattice(3, 3, 3), octet_lattice(4, 4, 4)]
    if not args.quick:
        robots.append(octet_lattice(6, 6, 6))
    backends = ["schur", "daqp", "piqp", "piqp-dense", "clarabel", "cvxpy"]
    print(f"{'robot':>14} {'vars':>6} {'ineq':>6} {'active':>6}  " + "  ".join(f"{b:>20}" for b in backends))
    print(f"{'':>14} {'':>6} {'':>6} {'':>6}  " + "  ".join(f"{'wall/cpu ms  err':>20}" for _ in backends))
    for robot in robots:
        prob = step_shaped_qp(robot)
        ref = solve_qp(prob, "clarabel")
        active = float(np.mean(prob.G @ ref.x >= prob.h - 1e-6))
        cells = []
        for backend in backends:
            N = prob.n
            if (backend in ("daqp", "piqp-dense") and N > 1200) or (backend == "cvxpy" and N > 3500):
                cells.append(f"{'-':>20}")
                continue
            reps = 15 if N < 600 else (5 if N < 1500 else 3)
            try:
                wall, cpu, res = timed(prob, backend, reps)
            except SolverError as exc:
                cells.append(f"{'fail: ' + str(exc)[:13]:>20}")
                continue
            err = float(np.max(np.abs(res.x - ref.x))) if res.ok else float("nan")
            cells.append(f"{wall * 1e3:>7.2f}/{cpu * 1e3:<7.2f}{err:>6.0e}")
        print(f"{robot.name:>14} {prob.n:>6} {prob.G.shape[0]:>6} {active:>6.0%}  " + "  ".join(cells), flush=True)


if __name__ == "__main__":
    main()
