"""Recovery that knows about singularities: the guarded ladder and the sigma ascent (issue 21).

With the sound guard on (``LocomotionOptions.min_sigma``), a step can be infeasible for a
reason the paper's ladder (:mod:`larkit.locomotion.recovery`) does not address: the robot's
own rigidity, sigma(R) (the (3n-6)-th singular value of the rigidity matrix, eq. 5), sits
at the floor, and every step that moves the centre of mass would take it below. Going back
to the nominal shape does not help there (measured on pyramid34's formation S: sigma(R)
stays at the floor for hundreds of steps), because the formation velocity (eq. 15) is blind
to a flex that the lengths do not see.

So the guarded ladder inserts one rung, **3: raise sigma**, before the nominal-shape rungs:

====== ========================================= ============ ============ ========
level  objective                                 CoM speed    CoM rows     margin
====== ========================================= ============ ============ ========
0-2    as the paper's ladder (cost, formation)
3      raise sigma(R): Tracking of the ascent    0 (held)     yes          default
       velocity :func:`ascent_velocity`
4-6    the paper's levels 3-5 (nominal shape)
====== ========================================= ============ ============ ========

The rung is held for ``SOUND_HOLD_STEPS[3]`` steps: measured at the stall of the guarded
formation S (step 142, where the rung is first taken), 20 ascent steps raise sigma(R) from
the floor 0.0020 to 0.040 with the centre of mass held, while 20 steps back toward the
nominal shape leave it at 0.0020 (``benchmarks/bench_sound_recovery.py``). Every ascent step is a
motion step of Algorithm 1 like any other: certified, and under the guard's own cuts.

With the guard off none of this is used: the paper's ladder is unchanged.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from ..model import Robot
from ..tolerances import TOL
from .recovery import HOLD_STEPS, LEVELS, Attempt

__all__ = ["SOUND_HOLD_STEPS", "SOUND_LEVELS", "ascent_direction", "ascent_velocity", "ladder"]

#: The guarded ladder: the paper's levels 0-2, the sigma ascent, the paper's 3-5 (renumbered 4-6).
SOUND_LEVELS: tuple[Attempt, ...] = (
    *LEVELS[:3],
    Attempt(3, "sigma", 0.0, True),
    *(Attempt(a.level + 1, a.objective, a.speed_scale, a.hold_com, a.margin) for a in LEVELS[3:]),
)

#: Steps each guarded rung is held before decaying (the ascent: 20, see the module docstring).
SOUND_HOLD_STEPS: tuple[int, ...] = (*HOLD_STEPS[:3], 20, *HOLD_STEPS[3:])


def ladder(guarded: bool) -> tuple[tuple[Attempt, ...], tuple[int, ...]]:
    """``(levels, hold_steps)``: the guarded ladder when ``guarded``, else the paper's."""
    return (SOUND_LEVELS, SOUND_HOLD_STEPS) if guarded else (LEVELS, HOLD_STEPS)


def ascent_direction(
    positions: np.ndarray, edges: np.ndarray, R: sp.csr_matrix, A_eq: sp.csr_matrix, floor: float
) -> tuple[np.ndarray, float]:
    r"""A unit motion ``d`` ``(3n,)`` that raises every low singular value of R and H at once.

    The low singular values are those of R (up to its (3n-6)-th) and of ``H = [R; C]``
    (``C`` the contact rows of ``A_eq``, rows holding one coordinate) below
    ``TOL.sigma_cluster`` times ``max(min(sigma_R, sigma_H), floor)``: where several
    cluster, raising the smallest alone lowers the next (the reason the guard cuts them
    all), and at a high floor it is sigma(H) that binds (measured: the formation S at
    ``--min-sigma 0.02``). With their gradients ``g_i``
    (:func:`larkit.step.sigma.sigma_min_gradient`) projected on the motions that keep the
    equalities (``A_eq d = 0``: contacts held, the centre of mass still, a locked
    actuator), ``d`` is the least-norm solution of ``g_i . d >= 1`` for all ``i``:
    ``d = Q G_Q^T lam``, ``lam >= 0`` the solution of the dual
    ``min 1/2 ||G_Q^T lam||^2 - 1^T lam`` (``Q`` an orthonormal basis of the null space of
    ``A_eq``, ``G_Q = G Q``), solved as non-negative least squares.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    R : scipy.sparse.csr_matrix (m, 3n)
        The rigidity matrix at ``positions`` (eq. 5).
    A_eq : scipy.sparse.csr_matrix (p, 3n)
    floor : float
        The guard's floor.

    Returns
    -------
    d : ndarray (3n,)
        Unit norm; zeros when no motion within the equalities raises them.
    sigma_R : float
        The (3n-6)-th singular value of R at ``positions``.
    """
    from scipy.optimize import nnls

    from ..step.sigma import held_rows, sigma_min_gradient

    N = positions.size
    Rd = R.toarray()
    U, s, Vt = scipy.linalg.svd(Rd, full_matrices=False)
    k = N - 7  # the (3n-6)-th singular value, from 0
    if R.shape[0] < N - 6:
        return np.zeros(N), 0.0
    held = held_rows(A_eq, N)
    pairs_H: list[tuple[float, np.ndarray, np.ndarray]] = []
    lowest = float(s[k])
    if held.shape[0] and Rd.shape[0] + held.shape[0] >= N:
        UH, sH, VHt = scipy.linalg.svd(np.vstack([Rd, held.toarray()]), full_matrices=False)
        pairs_H = [(float(sH[i]), UH[:, i], VHt[i]) for i in range(N - 1, -1, -1)]
        lowest = min(lowest, float(sH[N - 1]))
    cap = TOL.sigma_cluster * max(lowest, floor)
    pairs = [(float(s[i]), U[:, i], Vt[i]) for i in range(k, -1, -1) if s[i] < cap]
    pairs += [p for p in pairs_H if p[0] < cap]
    if not pairs:  # only when both sigmas and the floor are 0
        pairs = [(float(s[k]), U[:, k], Vt[k])]
    G = np.array([sigma_min_gradient(positions, edges, u, v) for _, u, v in pairs])
    Q = scipy.linalg.null_space(A_eq.toarray()) if A_eq.shape[0] else np.eye(N)
    GQ = G @ Q
    # the dual, min 1/2 ||GQ^T lam||^2 - 1^T lam over lam >= 0, as a non-negative least
    # squares problem: with GQ w = 1, it is 1/2 ||GQ^T lam - w||^2 up to a constant
    w = np.linalg.lstsq(GQ, np.ones(len(pairs)), rcond=None)[0]
    lam, _ = nnls(GQ.T, w)
    d = Q @ (GQ.T @ lam)
    norm = float(np.linalg.norm(d))
    return (d / norm if norm > 0 else np.zeros(N)), float(s[k])


def ascent_velocity(robot: Robot, positions: np.ndarray, A_eq: sp.csr_matrix, speed: float, floor: float) -> np.ndarray:
    """The desired velocity ``(3n,)`` (m/s) of the ascent rung: :func:`ascent_direction` at ``speed``."""
    from ..kinematics import rigidity_matrix

    R = rigidity_matrix(positions, robot.edges)
    d, _ = ascent_direction(positions, robot.edges, R, A_eq, floor)
    return speed * d
