"""A solver failure is not infeasibility (issue 14, item 4): confirmation, fallbacks, stop reasons."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from larkit.errors import SolverError
from larkit.kinematics import com_matrix, contact_matrix
from larkit.objectives import MinRate, SparseRate
from larkit.qp import QPProblem, QPResult
from larkit.qp import schur as schur_mod
from larkit.robots import get_robot
from larkit.step import StepOptions, next_config
from larkit.step.infeasibility import confirm_infeasible, least_violation


@pytest.fixture(scope="module")
def pyramid():
    return get_robot("pyramid34")


def _step_instance(robot, v_cm):
    pos = robot.positions.copy()
    ground = np.flatnonzero(pos[:, 2] < 1e-9)
    C = contact_matrix(robot.n_vertices, ground, "xyz")
    A = sp.vstack([C, com_matrix(robot.masses)], format="csr")
    return pos, A, np.concatenate([np.zeros(C.shape[0]), v_cm])


def _elastic_linprog(problem: QPProblem) -> float:
    """The least violation by a second solver (HiGHS through scipy), dense, for comparison."""
    N = problem.n
    G, h = problem.stacked_inequalities()
    A = problem.A.toarray()
    Gd = G.toarray()
    ones = lambda k: -np.ones((k, 1))  # noqa: E731
    A_ub = np.vstack([np.hstack([A, ones(len(A))]), np.hstack([-A, ones(len(A))]), np.hstack([Gd, ones(len(Gd))])])
    b_ub = np.concatenate([problem.b, -problem.b, h])
    c = np.zeros(N + 1)
    c[-1] = 1
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * N + [(0, None)], method="highs")
    assert res.status == 0
    return float(res.fun)


@pytest.mark.parametrize("seed", range(6))
def test_least_violation_agrees_with_a_second_solver(seed: int) -> None:
    rng = np.random.default_rng(seed)
    N, r, p = 6, 14, 2
    G = rng.normal(size=(r, N))
    A = rng.normal(size=(p, N))
    x0 = rng.normal(size=N)
    h = G @ x0 + rng.uniform(-1.0, 0.5, size=r)  # some rows violated at x0: may or may not be feasible
    prob = QPProblem(sp.identity(N), np.zeros(N), A, A @ x0, G, h, lb=-3 * np.ones(N), ub=3 * np.ones(N))
    x, viol, lower = least_violation(prob)
    ref = _elastic_linprog(prob)
    assert viol == pytest.approx(ref, abs=1e-7)
    assert lower <= ref + 1e-7  # the dual objective is a lower bound
    eq, ineq = prob.residuals(x)
    assert max(eq, ineq) == viol


def test_confirmation_of_hand_made_cases() -> None:
    # x0 <= -1 and x0 >= 1: the least violation is exactly 1 (x0 = 0 splits it)
    bad = QPProblem(sp.identity(2), np.zeros(2), None, None, np.array([[1.0, 0], [-1.0, 0]]), np.array([-1.0, -1.0]))
    conf = confirm_infeasible(bad, "daqp: exitflag -1")
    assert conf.infeasible and conf.violation == pytest.approx(1.0, abs=1e-8)
    assert conf.lower_bound == pytest.approx(1.0, abs=1e-6)
    assert "daqp: exitflag -1" in conf.describe() and "infeasible" in conf.second
    # the same rows 1e-9 apart: feasible within what solve_qp accepts, so a solver failure
    near = QPProblem(sp.identity(2), np.zeros(2), None, None, bad.G, np.array([-1.0, 1.0 - 1e-9]))
    conf = confirm_infeasible(near, "clarabel AlmostPrimalInfeasible")
    assert not conf.infeasible and "feasible" in conf.second and conf.violation <= conf.threshold
    # inconsistent equalities are infeasible too
    eq = QPProblem(sp.identity(2), np.zeros(2), np.array([[1.0, 1.0], [1.0, 1.0]]), np.array([0.0, 1.0]))
    conf = confirm_infeasible(eq, "x")
    assert conf.infeasible and conf.violation == pytest.approx(0.5, abs=1e-8)


def test_backend_error_on_a_feasible_step_is_a_solver_failure(pyramid, monkeypatch) -> None:
    import larkit.step.rounds as driver

    def broken(*args, **kwargs):
        raise SolverError("backend exploded")

    monkeypatch.setattr(driver, "solve_qp", broken)
    pos, A, b = _step_instance(pyramid, np.array([0.05, 0.0, 0.0]))
    res = next_config(pyramid, pos, SparseRate(), 0.1, A_eq=A, b_eq=b)  # SparseRate: the general backend
    assert res.status == "solver_failure" and not res.ok
    assert "backend exploded" in res.reason and "second (phase-1 LP): feasible" in res.reason
    assert np.array_equal(res.positions, pos)


def test_false_infeasible_answer_is_a_solver_failure(pyramid, monkeypatch) -> None:
    import larkit.step.rounds as driver

    def liar(problem, *args, **kwargs):
        return QPResult("infeasible", None, float("nan"), "daqp", message="exitflag -1")

    monkeypatch.setattr(driver, "solve_qp", liar)
    pos, A, b = _step_instance(pyramid, np.array([0.05, 0.0, 0.0]))
    res = next_config(pyramid, pos, SparseRate(), 0.1, A_eq=A, b_eq=b)
    assert res.status == "solver_failure" and "first answer: infeasible" in res.reason


@pytest.mark.parametrize("break_backend", [False, True])
def test_true_infeasibility_is_confirmed(pyramid, monkeypatch, break_backend: bool) -> None:
    import larkit.step.rounds as driver

    if break_backend:  # even when the backend fails, a truly infeasible step is called infeasible
        monkeypatch.setattr(driver, "solve_qp", lambda *a, **k: (_ for _ in ()).throw(SolverError("boom")))
    pos, A, b = _step_instance(pyramid, np.array([2.0, 0.0, 0.0]))  # far beyond the rate limit
    res = next_config(pyramid, pos, SparseRate(), 0.1, A_eq=A, b_eq=b)
    assert res.status == "infeasible"
    assert "infeasibility confirmed by the phase-1 LP" in res.message


@pytest.mark.parametrize("failure", ["none", "linalg"])
def test_own_solver_failure_inside_a_step_falls_back_to_the_general_backend(pyramid, monkeypatch, failure) -> None:
    pos, A, b = _step_instance(pyramid, np.array([0.05, 0.02, 0.0]))
    ref = next_config(pyramid, pos, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(backend="clarabel"))
    assert ref.ok
    calls = []

    def fail(self, *args, **kwargs):
        calls.append(1)
        if failure == "linalg":
            raise np.linalg.LinAlgError("CG refactorisation: not positive definite")
        return None

    monkeypatch.setattr(schur_mod.SchurQP, "solve", fail)
    res = next_config(pyramid, pos, MinRate(), 0.1, A_eq=A, b_eq=b)  # backend "fast": the own solver first
    assert calls and res.ok
    np.testing.assert_allclose(res.x_dot, ref.x_dot, atol=1e-6)
    if failure == "linalg":
        assert "own QP solver failed" in res.message


def test_schur_checks_the_equality_residual() -> None:
    rng = np.random.default_rng(1)
    N = 5
    A = sp.csr_matrix(rng.normal(size=(2, N)))
    b = rng.normal(size=2)
    qp = schur_mod.SchurQP(sp.identity(N, format="csr"), rng.normal(size=N), A, b)
    G = sp.csr_matrix(np.zeros((1, N)))
    out = qp.solve(G, np.ones(1))
    assert out is not None and np.max(np.abs(A @ out[0] - b)) < 1e-12
    qp.x0 = qp.x0 + 1e-3 * rng.normal(size=N)  # a wrong factorisation: every row of G still holds
    assert qp.solve(G, np.ones(1)) is None


def test_solver_failure_stops_a_locomotion_run(tmp_path, monkeypatch) -> None:
    import json

    import larkit.step.rounds as driver
    from larkit.locomotion.controller import LocomotionOptions
    from larkit.locomotion.paths import WaypointPath
    from larkit.locomotion.rundir import FILES, run_locomotion

    monkeypatch.setattr(schur_mod.SchurQP, "solve", lambda self, *a, **k: None)
    monkeypatch.setattr(driver, "solve_qp", lambda *a, **k: (_ for _ in ()).throw(SolverError("boom")))
    robot = get_robot("octet-1x1x1")

    def path(com):
        return WaypointPath("short", com[:2] + np.array([[0.25, 0.0]]), com[:2].copy())

    s = run_locomotion(robot, path, LocomotionOptions(speed=0.1, max_steps=20), tmp_path / "run", figures=False)
    assert s["stop_reason"] == "solver_failure"
    assert json.loads((tmp_path / "run" / FILES["summary"]).read_text())["stop_reason"] == "solver_failure"
