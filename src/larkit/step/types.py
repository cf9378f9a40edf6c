"""Data types of the motion step (:mod:`larkit.step`): its options, its result, argument checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..model import Robot, check_positions
from ..qp.schur import FactorCache

__all__ = ["FactorCache", "StepOptions", "StepResult"]


@dataclass(frozen=True)
class StepOptions:
    """Options of :func:`next_config`.

    Attributes
    ----------
    backend : str
        ``"fast"``: the factorised dual active-set solver (:mod:`larkit.qp.schur`) when the
        objective allows it, with ``fallback_backend`` whenever it cannot certify an
        optimum; or any :func:`larkit.qp.solve_qp` backend name for every solve.
    fallback_backend : str
        General backend behind the fast path, and the one that decides infeasibility.
    rate_limit : float or None
        Largest ``|L_dot|`` (m/s); ``None`` takes ``robot.limits.rate_limit`` (which may
        itself be ``None``, no limit); ``math.inf`` disables the limit.
    margin : float or None
        The margin of linearised constraints (m or rad); ``None``: ``TOL.step_margin``.
    activation : float or None
        Constraints with ``g(x) < activation`` at the start are linearised from the first
        round; ``None``: ``10 * margin``.
    max_rounds : int
        QP solves per attempt before the step is shortened.
    max_halvings : int
        How often ``dt`` may be halved when rounds or certification do not converge.
    certify : str
        ``"own"`` (:mod:`larkit.step.certify`: reuses the step's candidate set and trial
        values, about 1 ms), ``"sweep"`` (:func:`larkit.constraints.sweep.certify_motion`,
        the project's stand-alone certifier: its own broad phase, 4-70 ms per step),
        ``"auto"`` (``"sweep"`` when importable, else ``"own"``), or ``"off"``. With
        obstacles, ``"sweep"`` and ``"auto"`` certify with ``"own"`` (``certify_motion``
        has no obstacle class).
    exhaustive : bool
        Re-evaluate every constraint with ``evaluate_constraints`` at each trial point
        (the paper's loop, slower) instead of the start's candidate set plus a motion bound.
    min_singular_value : float or None
        Report (in ``StepResult.message`` and ``sigma_min``) when the smallest singular
        value of ``H = [R; held rows of A_eq]`` is below this; ``None``: not computed.
    keep_singular_value : bool
        Also keep ``sigma_min(H)`` and the robot's own rigidity (the (3n-6)-th singular
        value of R) at or above ``min_singular_value`` at the step's end, via linearised
        constraints ``sigma + dt (u^T dH v) >= min_singular_value`` cut at the start and
        again at every trial point where either is below (issue 21).
    tol : float
        QP tolerance.
    factor_cache : larkit.qp.schur.FactorCache or None
        Pass one cache to the consecutive steps of one robot: the previous step's
        factorisation then preconditions CG instead of refactorising (large robots only;
        results equal to solver tolerance). ``None``: every step factorises.
    """

    backend: str = "fast"
    fallback_backend: str = "auto"
    rate_limit: float | None = None
    margin: float | None = None
    activation: float | None = None
    max_rounds: int = 25
    max_halvings: int = 4
    certify: str = "own"
    exhaustive: bool = False
    min_singular_value: float | None = None
    keep_singular_value: bool = False
    tol: float = 1e-9
    factor_cache: FactorCache | None = None


@dataclass(frozen=True)
class StepResult:
    """Outcome of one motion step.

    Attributes
    ----------
    status : str
        ``"ok"``, ``"infeasible"`` (confirmed by a second method, ``step/infeasibility.py``)
        or ``"solver_failure"`` (the QP backend failed or called the problem infeasible,
        and the second method disagreed; ``reason`` gives both answers).
    x_dot : ndarray (3n,)
        Vertex velocities (m/s); zeros when infeasible.
    L_dot : ndarray (m,)
        Actuator commands ``R(x) x_dot`` (m/s), eq. 5.
    positions : ndarray (n, 3)
        ``x + dt x_dot``; the start unchanged when infeasible.
    dt : float
        The step actually taken (s); shorter than asked when it had to be shortened.
    rounds : int
        QP solves.
    active : list of str
        Linearised constraints and rate limits active at the solution.
    solve_time_s : float
        Wall time of the whole step.
    message : str
    min_clearance : float
        Certified lower bound of the smallest distance between actuators sharing no joint
        along the step (m); ``nan`` when clearance is off or the step is infeasible.
    reason : str
        Why the step is infeasible (empty when ok).
    involved : list of str
        Constraints involved in an infeasibility.
    sigma_min : float or None
        Smallest singular value of H at the start, when asked for.
    timings : dict
        Seconds spent in ``"constraints"``, ``"qp"``, ``"certify"``, ``"setup"``.
    sigma_rigidity : float or None
        The (3n-6)-th singular value of R at the start (the robot's own rigidity), when
        ``keep_singular_value``.
    """

    status: str
    x_dot: np.ndarray
    L_dot: np.ndarray
    positions: np.ndarray
    dt: float
    rounds: int
    active: list[str]
    solve_time_s: float
    message: str = ""
    min_clearance: float = float("nan")
    reason: str = ""
    involved: list[str] = field(default_factory=list)
    sigma_min: float | None = None
    timings: dict = field(default_factory=dict)
    sigma_rigidity: float | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def check_step_args(robot, positions, objective, dt, A_eq, b_eq, options):
    """Validate :func:`~larkit.step.next_config`'s arguments; ``(positions (n, 3), A (p, 3n) CSR, b (p,))``.

    Raises
    ------
    InputError
        Any argument of the wrong type, shape or value (one line saying which).
    """
    if not isinstance(robot, Robot):
        raise InputError(f"next_config: robot must be a larkit.model.Robot, got {type(robot).__name__}")
    pos = check_positions(positions, "positions")
    if pos.shape[0] != robot.n_vertices:
        raise InputError(f"positions: expected {robot.n_vertices} vertices, got {pos.shape[0]}")
    # the Protocol's isinstance check by hand (hasattr of each member: ~20x cheaper)
    if not (hasattr(objective, "qp_data") and hasattr(objective, "name")):
        raise InputError(f"next_config: objective {objective!r} has no qp_data method (see larkit.objectives)")
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating) or not (math.isfinite(dt) and dt > 0):
        raise InputError(f"next_config: dt must be a positive number of seconds, got {dt!r}")
    N = 3 * robot.n_vertices
    if A_eq is None:
        if b_eq is not None:
            raise InputError("next_config: b_eq given without A_eq")
        A, b = sp.csr_matrix((0, N)), np.zeros(0)
    else:
        try:  # (a CSR float matrix is used as it is: the step never modifies it)
            A = (
                A_eq
                if isinstance(A_eq, sp.csr_matrix) and A_eq.dtype == np.float64
                else sp.csr_matrix(A_eq, dtype=np.float64)
            )
        except (TypeError, ValueError) as exc:
            raise InputError(f"A_eq: expected a (p, {N}) matrix ({exc})") from None
        if A.shape[1] != N:
            raise InputError(f"A_eq: expected {N} columns (3 per vertex), got shape {A.shape}")
        b = np.zeros(A.shape[0]) if b_eq is None else np.asarray(b_eq, dtype=np.float64).reshape(-1)
        if b.shape != (A.shape[0],):
            raise InputError(f"b_eq: expected {A.shape[0]} values, got shape {np.shape(b_eq)}")
        if not (np.all(np.isfinite(A.data)) and np.all(np.isfinite(b))):
            raise InputError("A_eq, b_eq: hold a non-finite value")
    if not isinstance(options, StepOptions):
        raise InputError(f"next_config: options must be StepOptions, got {type(options).__name__}")
    if options.certify not in ("auto", "own", "sweep", "off"):
        raise InputError(f"StepOptions.certify: expected 'own', 'sweep', 'auto' or 'off', got {options.certify!r}")
    return pos, A, b
