"""Linear-elastic equilibrium of the pin-jointed truss under gravity, contacts pinned.

The model (docs/statics.md): joints are pins carrying their own mass plus half of each
incident actuator's; actuators are axial springs of stiffness ``k``; every contact vertex
is held in x, y and z (the no-slip model ``C x_dot = 0`` that the step uses). With ``R``
the unit-row rigidity matrix of eq. 5 split into free and held columns, the displacement
``u_f`` solves ``K_ff u_f = w_f`` with ``K_ff = R_f^T diag(k) R_f``; the axial forces are
``t = diag(k) R_f u_f`` (tension positive) and the reactions ``r_c = R_c^T t - w_c``.
Equilibrium at every joint reads ``R^T t = w + r`` (the weights ``w`` point along -z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError, NotRigidError
from ..kinematics import rigidity_matrix
from ..model import ActuatorLimits, Robot
from ..tolerances import TOL

__all__ = ["StaticsResult", "joint_loads", "solve_statics", "supported_split"]

#: Above this many free coordinates the supported stiffness is factorised sparse (a dense
#: Cholesky and eigvalsh of 600 coordinates cost ~180 ms, the sparse LU ~20 ms).
DENSE_LIMIT = 300


@dataclass(frozen=True)
class StaticsResult:
    """The static equilibrium of one configuration with its contacts.

    Attributes
    ----------
    axial_force : ndarray, shape (m,)
        Axial force of each actuator (N), tension positive. NaN when ``rigid`` is False.
    contact_force : ndarray, shape (n, 3)
        Force the ground exerts on each joint (N); zero rows at non-contacts.
    contacts : ndarray of int, shape (c,)
        The pinned vertices.
    normals : ndarray, shape (c, 3)
        Unit ground normal at each contact (+z on flat ground).
    limits : ActuatorLimits
        Where the force limits come from.
    rigid : bool
        Whether the framework with its supports is infinitesimally rigid, so that the
        elastic solution is unique (``sigma_min`` above the rank tolerance).
    sigma_min : float
        Smallest singular value of the unit-row rigidity matrix restricted to the free
        coordinates (dimensionless): the distance of the supported framework from a
        mechanism. Forces grow like ``weight / sigma_min`` as it approaches zero. inf when
        every joint is held (nothing can move).
    weight : float
        Total weight carried (N).
    displacement : ndarray, shape (n, 3)
        Elastic displacement of the joints (m); zero at contacts.
    lifted : ndarray of int
        Contacts released by the unilateral model because they would pull (empty when
        pinned); ``contacts`` holds the ones that carry load.
    contact_model : str
        ``"pinned"`` or ``"unilateral"``.
    """

    axial_force: np.ndarray
    contact_force: np.ndarray
    contacts: np.ndarray
    normals: np.ndarray
    limits: ActuatorLimits
    rigid: bool
    sigma_min: float
    weight: float
    displacement: np.ndarray = field(repr=False)
    lifted: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    contact_model: str = "pinned"

    @property
    def normal_force(self) -> np.ndarray:
        """Normal component ``f_n`` of each contact's reaction (N), shape ``(c,)``; < 0 pulls."""
        return np.einsum("ij,ij->i", self.contact_force[self.contacts], self.normals)

    @property
    def tangential_force(self) -> np.ndarray:
        """Magnitude ``||f_t||`` of each contact's tangential reaction (N), shape ``(c,)``."""
        f = self.contact_force[self.contacts]
        ft = f - self.normal_force[:, None] * self.normals
        return np.linalg.norm(ft, axis=1)

    @property
    def min_normal_force(self) -> float:
        """The smallest normal force over the contacts (N); negative: the pose is not supported."""
        return float(self.normal_force.min()) if len(self.contacts) else math.nan

    @property
    def max_compression(self) -> float:
        """The largest compression (N, >= 0) over the actuators."""
        return float(max(0.0, -self.axial_force.min()))

    @property
    def max_tension(self) -> float:
        """The largest tension (N, >= 0) over the actuators."""
        return float(max(0.0, self.axial_force.max()))

    @property
    def compression_ratio(self) -> float:
        """Largest compression over ``limits.max_compression``; NaN without that limit."""
        c = self.limits.max_compression
        return math.nan if c is None else self.max_compression / c

    @property
    def tension_ratio(self) -> float:
        """Largest tension over ``limits.max_tension``; NaN without that limit."""
        c = self.limits.max_tension
        return math.nan if c is None else self.max_tension / c

    def load_ratios(self) -> np.ndarray:
        """Each actuator's force over the limit on its side (compression or tension), ``(m,)``.

        Zero where that side has no limit; > 1 means the limit is broken.
        """
        t = self.axial_force
        out = np.zeros_like(t)
        if self.limits.max_tension is not None:
            out = np.where(t > 0, t / self.limits.max_tension, out)
        if self.limits.max_compression is not None:
            out = np.where(t < 0, -t / self.limits.max_compression, out)
        return out

    def friction_utilisation(self, mu: float) -> float:
        """``max ||f_t|| / (mu f_n)`` over the contacts; > 1 slides, inf when some ``f_n <= 0``."""
        if not (math.isfinite(mu) and mu > 0):
            raise InputError(f"mu: must be a positive number, got {mu!r}")
        if not len(self.contacts):
            return math.nan
        fn, ft = self.normal_force, self.tangential_force
        with np.errstate(divide="ignore", invalid="ignore"):
            use = np.where(fn > 0, ft / (mu * np.where(fn > 0, fn, 1.0)), math.inf)
        return float(use.max())


def joint_loads(robot: Robot, gravity: float = 9.81) -> np.ndarray:
    """Gravity load on each joint (N), shape ``(n, 3)``, along -z.

    A joint carries its own mass (``robot.masses``) plus half of each incident actuator's
    ``limits.mass``.
    """
    mass = np.array(robot.masses, dtype=np.float64)
    if robot.limits.mass:
        np.add.at(mass, robot.edges.ravel(), 0.5 * robot.limits.mass)
    loads = np.zeros((robot.n_vertices, 3))
    loads[:, 2] = -gravity * mass
    return loads


def supported_split(n_vertices: int, contacts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The free and held state coordinates (vertex-major) when ``contacts`` are pinned."""
    held = np.zeros(3 * n_vertices, dtype=bool)
    held[(3 * contacts[:, None] + np.arange(3)).ravel()] = True
    return np.flatnonzero(~held), np.flatnonzero(held)


def _check_contacts(contacts: object, n: int) -> np.ndarray:
    c = np.asarray(contacts)
    if c.dtype == bool:
        if c.shape != (n,):
            raise InputError(f"contacts: a boolean mask needs shape ({n},), got {c.shape}")
        c = np.flatnonzero(c)
    if c.size and c.dtype.kind not in "iu":
        raise InputError(f"contacts: expected vertex indices, got dtype {c.dtype}")
    c = np.unique(c.astype(np.int64).reshape(-1))
    if c.size and (c[0] < 0 or c[-1] >= n):
        bad = int(c[0] if c[0] < 0 else c[-1])
        raise InputError(f"contacts: vertex {bad} does not exist (there are {n} vertices)")
    return c


class _Factor:
    """A factorisation of the SPD matrix ``K_ff``, dense (Cholesky) or sparse (LU)."""

    def __init__(self, K: sp.csc_matrix) -> None:
        self.dense = K.shape[0] <= DENSE_LIMIT
        if self.dense:
            self.K = K.toarray()
            self.cho = scipy.linalg.cho_factor(self.K, check_finite=False)
        else:
            self.K = K
            # K is symmetric positive definite: a symmetric ordering, pivots on the diagonal.
            self.lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self.dense:
            return scipy.linalg.cho_solve(self.cho, b, check_finite=False)
        return self.lu.solve(b)

    def lambda_min(self) -> float:
        """Smallest eigenvalue of K_ff: Lanczos on the inverse, through the factor."""
        if self.K.shape[0] == 0:  # every joint held: nothing can move, no mechanism at all
            return math.inf
        if self.dense:
            return float(scipy.linalg.eigvalsh(self.K, subset_by_index=[0, 0])[0])
        N = self.K.shape[0]
        op = spla.LinearOperator((N, N), matvec=self.lu.solve, dtype=np.float64)
        mu = spla.eigsh(op, k=1, which="LA", v0=np.ones(N), tol=1e-4, return_eigenvectors=False)
        return float(1.0 / mu[0])

    def pivot_min(self) -> float:
        """A cheap lower bound on the scale of K's smallest eigenvalue: its smallest pivot."""
        if self.K.shape[0] == 0:  # every joint held (see lambda_min)
            return math.inf
        if self.dense:
            return float(np.min(np.diag(self.cho[0])) ** 2)
        return float(np.min(np.abs(self.lu.U.diagonal())))


def _nan_result(robot: Robot, contacts: np.ndarray, normals: np.ndarray, sigma: float, weight: float) -> StaticsResult:
    n, m = robot.n_vertices, robot.n_edges
    cf = np.zeros((n, 3))
    cf[contacts] = math.nan
    return StaticsResult(
        np.full(m, math.nan), cf, contacts, normals, robot.limits, False, sigma, weight, np.full((n, 3), math.nan)
    )


def solve_statics(
    robot: Robot,
    positions: np.ndarray,
    contacts: np.ndarray,
    *,
    gravity: float = 9.81,
    normals: np.ndarray | None = None,
    on_flexible: str = "raise",
    contact_model: str = "pinned",
    sigma: bool = True,
) -> StaticsResult:
    """Axial forces and contact reactions of ``robot`` at ``positions``, ``contacts`` pinned.

    Parameters
    ----------
    robot : Robot
        Graph, joint masses, actuator mass, stiffness and force limits.
    positions : ndarray, shape (n, 3)
        The configuration (m).
    contacts : array of int, shape (c,), or bool mask (n,)
        The vertices pinned to the ground.
    gravity : float
        m/s^2, along -z.
    normals : ndarray, shape (c, 3), optional
        Unit ground normals at the contacts (sorted by vertex); +z by default.
    contact_model : {"pinned", "unilateral"}
        ``"pinned"``: every contact holds in x, y and z, pushing or pulling (the no-slip
        model of the step; a pull, ``f_n < 0``, means the pose is not supported as
        assumed). ``"unilateral"``: contacts that would pull lift off (are released one
        at a time, the hardest pull first) so every remaining contact pushes; when the
        rest cannot hold the robot it tips (``rigid`` False).
    sigma : bool
        Compute ``sigma_min`` (Lanczos through the factorisation, ~50 solves: most of the
        cost on large lattices). False: ``sigma_min`` is NaN and a flexible support is
        detected by a vanishing pivot of the factorisation only (exact flexes, not near ones).
    on_flexible : {"raise", "nan"}
        What to do when the supported framework is not infinitesimally rigid: raise
        :class:`NotRigidError`, or return a result with ``rigid=False`` and NaN forces.

    Returns
    -------
    StaticsResult

    Raises
    ------
    InputError
        Bad positions, contacts, gravity or option.
    NotRigidError
        ``on_flexible="raise"`` and the framework with its supports has a flex, so the
        elastic forces are not unique (or infinite).
    """
    if contact_model not in ("pinned", "unilateral"):
        raise InputError(f"contact_model: expected 'pinned' or 'unilateral', got {contact_model!r}")
    if on_flexible not in ("raise", "nan"):
        raise InputError(f"on_flexible: expected 'raise' or 'nan', got {on_flexible!r}")
    if not (math.isfinite(gravity) and gravity >= 0):
        raise InputError(f"gravity: must be a finite number >= 0 m/s^2, got {gravity!r}")
    pos = np.asarray(positions, dtype=np.float64)
    n = robot.n_vertices
    if pos.shape != (n, 3) or not np.all(np.isfinite(pos)):
        raise InputError(f"positions: expected a finite ({n}, 3) array, got shape {pos.shape}")
    c = _check_contacts(contacts, n)
    if normals is None:
        nrm = np.tile([0.0, 0.0, 1.0], (len(c), 1))
    else:
        nrm = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        if nrm.shape != (len(c), 3) or not np.all(np.isfinite(nrm)):
            raise InputError(f"normals: expected a finite ({len(c)}, 3) array, got shape {nrm.shape}")
        nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    loads = joint_loads(robot, gravity).reshape(-1)
    weight = float(-loads.sum())
    R = rigidity_matrix(pos, robot.edges).tocsc()
    if contact_model == "pinned":
        res = _solve_pinned(robot, R, loads, c, nrm, weight, sigma)
    else:
        # Unilateral contacts, release only: free the contact that pulls hardest and solve
        # again, until every held contact pushes. A released contact is not taken back (an
        # exact active set cycles on pyramid34), so one may sink by the elastic
        # displacement (~1e-4 m at k = 1e5 N/m): docs/statics.md.
        active = np.ones(len(c), dtype=bool)
        while True:
            res = _solve_pinned(robot, R, loads, c[active], nrm[active], weight, sigma)
            fn = res.normal_force if res.rigid else np.zeros(0)
            if not fn.size or fn.min() >= -TOL.statics_pull_rtol * weight:
                break
            active[np.flatnonzero(active)[int(np.argmin(fn))]] = False
        res = replace(res, lifted=c[~active], contact_model="unilateral")
    if not res.rigid and on_flexible == "raise":
        cc = res.contacts
        raise NotRigidError(
            f"statics: the framework with contacts {cc.tolist()[:8]}{'...' if len(cc) > 8 else ''} pinned is not "
            f"infinitesimally rigid (smallest singular value {res.sigma_min:.3g}): the elastic forces are not unique"
            + (" (it tips: the contacts that would pull were released)" if len(res.lifted) else "")
        )
    return res


def _solve_pinned(
    robot: Robot, R: sp.csc_matrix, loads: np.ndarray, c: np.ndarray, nrm: np.ndarray, weight: float, want_sigma: bool
) -> StaticsResult:
    n = robot.n_vertices
    free, held = supported_split(n, c)
    k = robot.limits.axial_stiffness
    Rf = R[:, free]
    # Rank tolerance of larkit.rigidity on the unit-row R: the same separation of true zeros.
    a = abs(Rf)
    smax = float(np.sqrt(a.sum(axis=0).max() * a.sum(axis=1).max())) if Rf.shape[1] else 1.0
    tol = TOL.rank_rtol * max(Rf.shape) * smax
    if Rf.shape[1] > Rf.shape[0] or len(c) == 0:
        sigma = 0.0
    else:
        K = (Rf.T @ Rf).tocsc() * k
        try:
            fac = _Factor(K)
            if want_sigma:
                sigma = math.sqrt(max(fac.lambda_min() / k, 0.0))
            else:  # a vanishing pivot: an exact flex; sigma itself is not computed
                sigma = math.nan if fac.pivot_min() / k > tol**2 else 0.0
        except (np.linalg.LinAlgError, RuntimeError):  # not positive definite / exactly singular
            sigma = 0.0
    if not sigma > tol and not math.isnan(sigma):
        return _nan_result(robot, c, nrm, sigma, weight)
    uf = fac.solve(loads[free])
    t = k * (Rf @ uf)
    u = np.zeros(3 * n)
    u[free] = uf
    reaction = np.zeros(3 * n)
    reaction[held] = R[:, held].T @ t - loads[held]
    return StaticsResult(t, reaction.reshape(n, 3), c, nrm, robot.limits, True, sigma, weight, u.reshape(n, 3))
