r"""QP backends behind one function, :func:`solve_qp`.

.. math::

    \min_x \tfrac12 x^T P x + q^T x \quad\text{s.t.}\quad A x = b,\; G x \le h,\; lb \le x \le ub

Backends (measured on the motion step's shapes by ``benchmarks/bench_qp_backends.py``;
numbers in ``docs/algorithm1.md``):

``"schur"``
    larkit's own dual active-set solver on a factorised KKT matrix (:mod:`.schur`). Exact
    to round-off; returns ``None`` internally when it cannot certify, and then
    :func:`solve_qp` falls back to ``"auto"``'s general choice.
``"daqp"``
    dense dual active set; fastest general backend up to a few hundred variables.
``"piqp"``, ``"piqp-dense"``
    proximal interior point; the sparse one is the general choice above that.
``"clarabel"``
    interior point; the robust reference.
``"cvxpy"``
    cvxpy with Clarabel (tests and benchmarks only; slow set-up).
``"auto"``
    ``daqp`` up to :data:`AUTO_DENSE_MAX` variables, ``piqp`` above; ``clarabel`` when
    either fails.

Every backend failure becomes :class:`larkit.errors.SolverError` or an ``"infeasible"``
status; a backend's own exception never leaks. Every ``"optimal"`` answer is checked
against the problem's residuals before it is returned (a backend that claims success with
an infeasible point raises ``SolverError``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import InputError, SolverError
from ._problem import QPProblem, QPResult

__all__ = ["AUTO_DENSE_MAX", "BACKENDS", "QPProblem", "QPResult", "solve_qp"]

#: ``"auto"`` uses DAQP (dense) up to this many variables and PIQP (sparse) above.
AUTO_DENSE_MAX = 250


def _clarabel(problem: QPProblem, tol: float) -> QPResult:
    from . import clarabel_backend

    return clarabel_backend.solve(problem, tol=tol)


def _piqp(problem: QPProblem, tol: float) -> QPResult:
    from . import piqp_backend

    return piqp_backend.solve(problem, tol=tol)


def _piqp_dense(problem: QPProblem, tol: float) -> QPResult:
    from . import piqp_backend

    return piqp_backend.solve(problem, dense=True, tol=tol)


def _daqp(problem: QPProblem, tol: float) -> QPResult:
    from . import daqp_backend

    return daqp_backend.solve(problem, tol=tol)


def _cvxpy(problem: QPProblem, tol: float) -> QPResult:
    from . import cvxpy_backend

    return cvxpy_backend.solve(problem, tol=tol)


def _schur(problem: QPProblem, tol: float) -> QPResult:
    from . import schur

    out = schur.solve(problem, tol=tol)
    return out if out is not None else _auto(problem, tol)


def _auto(problem: QPProblem, tol: float) -> QPResult:
    try:
        return _daqp(problem, tol) if problem.n <= AUTO_DENSE_MAX else _piqp(problem, tol)
    except SolverError:
        # e.g. DAQP on dependent equalities, PIQP at its iteration limit: the robust reference decides
        return _clarabel(problem, tol)


BACKENDS: dict[str, Callable[[QPProblem, float], QPResult]] = {
    "auto": _auto,
    "schur": _schur,
    "daqp": _daqp,
    "piqp": _piqp,
    "piqp-dense": _piqp_dense,
    "clarabel": _clarabel,
    "cvxpy": _cvxpy,
}


def solve_qp(problem: QPProblem, backend: str = "auto", *, tol: float = 1e-9, check_tol: float = 1e-6) -> QPResult:
    """Solve a convex QP with the named backend.

    Parameters
    ----------
    problem : QPProblem
    backend : str
        One of :data:`BACKENDS`.
    tol : float
        Tolerance handed to the backend.
    check_tol : float
        Largest accepted residual of an ``"optimal"`` answer, relative to
        ``max(1, |b|, |h|)``.

    Returns
    -------
    QPResult
        ``status`` is ``"optimal"`` or ``"infeasible"``.

    Raises
    ------
    InputError
        Unknown backend.
    SolverError
        The backend failed (iteration limit, numerical trouble, a missing package), or
        claimed an optimum that violates the constraints.
    """
    try:
        run = BACKENDS[backend]
    except KeyError:
        raise InputError(f"solve_qp: unknown backend {backend!r}; choose from {sorted(BACKENDS)}") from None
    try:
        result = run(problem, tol)
    except ImportError as exc:
        raise SolverError(f"QP backend {backend!r} is not installed ({exc}); pip install it") from None
    if result.ok:
        x = result.x
        if x is None or x.shape != (problem.n,) or not np.all(np.isfinite(x)):
            raise SolverError(f"{result.backend}: returned a non-finite solution")
        eq, viol = problem.residuals(x)
        scale = max(1.0, float(np.max(np.abs(problem.b), initial=0.0)), float(np.max(np.abs(problem.h), initial=0.0)))
        if max(eq, viol) > check_tol * scale:
            raise SolverError(
                f"{result.backend}: claimed an optimum with residuals {eq:.2e} (equalities), {viol:.2e} (inequalities)"
            )
    return result
