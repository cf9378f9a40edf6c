"""Rigidity analysis of section III: rank of R(x), infinitesimal and minimal rigidity,
flexes, self-stresses, generic rigidity and controllability (Prop. 1 and 2).

Small frameworks (``3n <= DENSE_LIMIT``) use a dense SVD of R. Larger ones work on the
sparse Gram matrices: the null space of R is the null space of ``R^T R`` and the
self-stresses that of ``R R^T``; their few smallest eigenpairs come from shift-invert
Lanczos (``eigsh`` about a small negative shift, so the factorised matrix is positive
definite), which costs a sparse factorisation instead of an O(n^3) SVD.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .kinematics import H_matrix, contact_matrix, rigidity_matrix, trivial_motions
from .model import Robot
from .tolerances import TOL

__all__ = [
    "DENSE_LIMIT",
    "ControllabilityReport",
    "RigidityReport",
    "analyse",
    "controllability",
    "flexes",
    "is_generically_rigid",
    "rank",
    "required_rank",
    "self_stresses",
    "trivial_motions",
]

#: Above this many columns (3n) the analysis switches to sparse eigensolvers.
DENSE_LIMIT = 600


def required_rank(n_vertices: int) -> int:
    """Rank of R for an infinitesimally rigid framework in R^3: ``3n - 6`` (1 for n = 2, 0 for n = 1)."""
    return 3 * n_vertices - 6 if n_vertices >= 3 else (1 if n_vertices == 2 else 0)


def _tol(sigma_max: float, shape: tuple[int, int]) -> float:
    return TOL.rank_rtol * max(shape) * sigma_max


def _sigma_max(A: sp.spmatrix) -> float:
    # ||A||_2 <= sqrt(||A||_1 ||A||_inf): a cheap, safe upper bound for the rank threshold.
    a = abs(A)
    return float(np.sqrt(a.sum(axis=0).max() * a.sum(axis=1).max()))


def _small_null_space(G: sp.spmatrix, tol_eig: float, k_start: int) -> tuple[np.ndarray, float]:
    """Null space of a PSD sparse matrix G by shift-invert Lanczos, growing k until a
    non-zero eigenvalue is found; also returns that smallest non-zero eigenvalue."""
    N = G.shape[0]
    k = min(k_start, N - 1)
    shift = -1e-3 * max(tol_eig, 1e-12) ** 0.5 - 1e-8
    while True:
        if k >= N - 1 or N <= 400:
            w, V = scipy.linalg.eigh(G.toarray())
        else:
            w, V = spla.eigsh(G.tocsc(), k=k, sigma=shift, which="LM", v0=np.ones(N) / np.sqrt(N))
        order = np.argsort(w)
        w, V = w[order], V[:, order]
        zero = w <= tol_eig
        if not zero.all() or k >= N - 1 or N <= 400:
            first_nonzero = float(w[~zero][0]) if (~zero).any() else 0.0
            return V[:, zero], first_nonzero
        k = min(2 * k, N - 1)


def _null_space_and_sigma(A: sp.spmatrix, k_start: int) -> tuple[np.ndarray, float]:
    """Orthonormal null-space basis of A (columns) and A's smallest non-zero singular
    value, dense or sparse by size."""
    if A.shape[1] <= DENSE_LIMIT:
        dense = A.toarray()
        if dense.shape[0] == 0:
            return np.eye(dense.shape[1]), 0.0
        _, s, Vt = scipy.linalg.svd(dense, full_matrices=True)
        r = int(np.sum(s > _tol(s[0], dense.shape)))
        return Vt[r:].T, float(s[r - 1]) if r else 0.0
    smax = _sigma_max(A)
    tol = _tol(smax, A.shape)
    N, eig = _small_null_space((A.T @ A).tocsc(), tol**2, k_start)
    return N, float(np.sqrt(max(eig, 0.0)))


def _null_space(A: sp.spmatrix, k_start: int) -> np.ndarray:
    return _null_space_and_sigma(A, k_start)[0]


def rank(R: sp.spmatrix | np.ndarray) -> int:
    """Numerical rank of R with the scale-aware tolerance of :data:`TOL.rank_rtol`."""
    R = sp.csr_matrix(R)
    return int(R.shape[1] - _null_space(R, 12).shape[1])


def flexes(positions: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(3n, f)`` of the non-trivial infinitesimal flexes (null(R) minus rigid motions)."""
    R = rigidity_matrix(positions, edges)
    N = _null_space(R, 12)
    T = trivial_motions(positions)
    # Remove the rigid-body part, then re-orthonormalise what is left.
    rest = N - T @ (T.T @ N)
    if rest.shape[1] == 0:
        return rest
    U, s, _ = scipy.linalg.svd(rest, full_matrices=False)
    return U[:, s > 1e-8]


def self_stresses(positions: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(m, s)`` of the self-stresses: ``w`` with ``R^T w = 0``."""
    R = rigidity_matrix(positions, edges)
    return _null_space(R.T.tocsr(), 12)


def is_generically_rigid(robot: Robot, seed: int = 0, trials: int = 2) -> bool:
    """Whether the graph is generically rigid in R^3: R has rank ``3n - 6`` at a random
    realisation (true with probability one for a generically rigid graph; two trials
    guard against an unlucky draw)."""
    rng = np.random.default_rng(seed)
    target = required_rank(robot.n_vertices)
    scale = float(np.ptp(robot.positions, axis=0).max()) or 1.0
    for _ in range(trials):
        p = rng.uniform(0, scale, size=robot.positions.shape)
        if rank(rigidity_matrix(p, robot.edges)) == target:
            return True
    return False


@dataclass(frozen=True)
class RigidityReport:
    """What :func:`analyse` finds about a framework (G, x)."""

    name: str
    n_vertices: int
    n_edges: int
    rank: int
    required_rank: int
    infinitesimally_rigid: bool
    minimally_rigid: bool
    n_flexes: int
    n_self_stresses: int
    n_redundant_actuators: int
    generically_rigid: bool
    controllable: bool
    sigma_min: float

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def analyse(robot: Robot, positions: np.ndarray | None = None, *, generic: bool = True) -> RigidityReport:
    """Rigidity of ``robot`` at ``positions`` (its nominal configuration by default).

    ``sigma_min`` is the smallest non-zero singular value of R: how far the framework is
    from losing infinitesimal rigidity.
    """
    pos = robot.positions if positions is None else np.asarray(positions, dtype=float)
    R = rigidity_matrix(pos, robot.edges)
    n, m = robot.n_vertices, robot.n_edges
    null, sigma_min = _null_space_and_sigma(R, 12)
    r = R.shape[1] - null.shape[1]
    need = required_rank(n)
    inf_rigid = r == need
    n_flex = 3 * n - r - trivial_motions(pos).shape[1] if n >= 2 else 0
    return RigidityReport(
        name=robot.name,
        n_vertices=n,
        n_edges=m,
        rank=r,
        required_rank=need,
        infinitesimally_rigid=inf_rigid,
        minimally_rigid=inf_rigid and m == need,
        n_flexes=max(n_flex, 0),
        n_self_stresses=m - r,
        n_redundant_actuators=m - r,
        generically_rigid=is_generically_rigid(robot) if generic else inf_rigid,
        controllable=inf_rigid,
        sigma_min=sigma_min,
    )


@dataclass(frozen=True)
class ControllabilityReport:
    """Controllability in the sense of Prop. 1 and 2 for a framework and a contact set.

    Attributes
    ----------
    controllable : bool
        Prop. 2: infinitesimally rigid, so every vertex velocity is reachable by
        commanding actuator rates and contact rates.
    holds_rigid_motion : bool
        The contacts remove every rigid-body motion: ``rank H = 3n``.
    exact_contacts : bool
        The contacts fix exactly the rigid-body motion: six rows, independent of R.
    independent_rates : bool
        Prop. 1: minimally rigid with exact contacts, so H is square and invertible and
        every actuator rate can be commanded independently.
    n_coordinated : int
        Rows of H beyond its rank: how many rates must follow the others (eq. 10).
    """

    controllable: bool
    holds_rigid_motion: bool
    exact_contacts: bool
    independent_rates: bool
    n_coordinated: int


def controllability(
    robot: Robot, contact_vertices: np.ndarray, coords: str | list[str] = "xyz", positions: np.ndarray | None = None
) -> ControllabilityReport:
    """Prop. 1 and 2 for ``robot`` held at ``contact_vertices`` (coordinates ``coords``)."""
    pos = robot.positions if positions is None else np.asarray(positions, dtype=float)
    R = rigidity_matrix(pos, robot.edges)
    C = contact_matrix(robot.n_vertices, contact_vertices, coords)
    H = H_matrix(R, C)
    rR, rH = rank(R), rank(H)
    n3 = 3 * robot.n_vertices
    inf_rigid = rR == required_rank(robot.n_vertices)
    holds = rH == n3
    exact = holds and C.shape[0] == n3 - rR and rH == rR + C.shape[0]
    return ControllabilityReport(
        controllable=inf_rigid,
        holds_rigid_motion=holds,
        exact_contacts=exact,
        independent_rates=exact and inf_rigid and robot.n_edges == rR,
        n_coordinated=H.shape[0] - rH,
    )
