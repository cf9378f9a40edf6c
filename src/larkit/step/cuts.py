"""The linearised constraints of the motion step (eq. 12 in margin form) and its candidate set.

A cut is ``g(y) + grad g(y) . (x + tfac dt x_dot - y) >= margin``: constraint ``g``
linearised at a configuration ``y`` (the start, a trial point, or a point inside the
motion where certification failed) and asked at the fraction ``tfac`` of the step.
:class:`Candidates` holds the constraints within a window ``W`` of their bound at the
start: the only rows the step evaluates at its trial points (the others are certified by
a motion bound, :func:`larkit.step.certify.motion_bounds`).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintOptions, ConstraintSet, evaluate_constraints
from ..constraints._block import fast_csr
from ..constraints.subset import evaluate_subset
from ..model import Robot
from ..tolerances import TOL

__all__ = ["Candidates", "Cuts", "active_names", "free_coordinates", "sub_rows", "take_rows", "trial_violations"]


class Cuts:
    """Linearised constraints ``J (x + tfac dt x_dot) >= c + margin_i`` in position space.

    Attributes
    ----------
    labels : list of str
        One line per cut naming its constraint (``ConstraintSet.describe``).
    count : int
        Number of cuts.
    """

    def __init__(self, N: int) -> None:
        self.N = N
        self.J: list[sp.csr_matrix] = []
        self.c: list[np.ndarray] = []
        self.marg: list[np.ndarray] = []
        self.tfac: list[np.ndarray] = []
        self.labels: list[str] = []
        self.count = 0

    def add(
        self, J: sp.csr_matrix, c: np.ndarray, marg: np.ndarray | float, tfac: np.ndarray | float, labels: list[str]
    ) -> None:
        """Add rows ``J (x + tfac dt x_dot) >= c + marg`` (``J`` (k, 3n), ``c`` (k,) metres)."""
        k = J.shape[0]
        if k == 0:
            return
        self.J.append(sp.csr_matrix(J))
        self.c.append(np.asarray(c, float))
        self.marg.append(np.broadcast_to(np.asarray(marg, float), (k,)).copy())
        self.tfac.append(np.broadcast_to(np.asarray(tfac, float), (k,)).copy())
        self.labels += labels
        self.count += k

    def add_at(self, J: sp.csr_matrix, g: np.ndarray, y: np.ndarray, margin: float, tfac: float, labels: list[str]):
        """Add ``g(y) + J (x + tfac dt x_dot - y) >= margin`` (``y`` (n, 3) or (3n,), metres)."""
        self.add(J, -g + J @ y.reshape(-1), margin, tfac, labels)

    def rows(self, x: np.ndarray, dt: float, relaxed: bool, n_extra: int) -> tuple[sp.csr_matrix, np.ndarray]:
        """``G x_dot <= h`` form: ``-(tfac dt) J x_dot <= J x - c - margin`` (no margin when ``relaxed``)."""
        if not self.count:
            return sp.csr_matrix((0, self.N + n_extra)), np.zeros(0)
        J = sp.vstack(self.J, format="csr")
        tf = np.concatenate(self.tfac)
        c = np.concatenate(self.c) + (0.0 if relaxed else np.concatenate(self.marg))
        G = sp.diags(-tf * dt) @ J
        if n_extra:
            G = sp.hstack([G, sp.csr_matrix((G.shape[0], n_extra))], format="csr")
        return sp.csr_matrix(G), J @ x - c


def take_rows(J: sp.csr_matrix, idx: np.ndarray) -> sp.csr_matrix:
    """``J[idx]`` for a CSR matrix and an integer index array, from the CSR arrays directly
    (scipy's fancy row indexing costs ~10x more on the step's small matrices; tested equal)."""
    idx = np.asarray(idx, dtype=np.int64)
    start = J.indptr[idx].astype(np.int64)
    counts = J.indptr[idx + 1].astype(np.int64) - start
    indptr = np.zeros(idx.size + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    pos = np.repeat(start - indptr[:-1], counts) + np.arange(int(indptr[-1]))
    out = fast_csr(J.data[pos], J.indices[pos], indptr, (idx.size, J.shape[1]))
    out.has_sorted_indices = J.has_sorted_indices
    return out


def sub_rows(cs: ConstraintSet, idx: np.ndarray) -> ConstraintSet:
    """The rows ``idx`` of a constraint set."""
    return ConstraintSet(cs.values[idx], take_rows(cs.jacobian, idx), cs.kind[idx], cs.members[idx], cs.edges)


def row_key(cs: ConstraintSet, i: int) -> tuple:
    """An identity of row ``i`` that survives re-evaluation: ``(kind, *members)``."""
    return (int(cs.kind[i]), *(int(v) for v in cs.members[i]))


def free_coordinates(A: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
    """``(3n,)`` 1.0 for coordinates not held by a single-entry equality row with ``b = 0``.

    A constraint that depends only on held coordinates (the ground under a contact vertex)
    cannot change in the step, so it is never linearised: its margin could not be restored.
    """
    free = np.ones(A.shape[1])
    single = np.flatnonzero(np.diff(A.indptr) == 1)
    held = single[b[single] == 0]
    free[A.indices[A.indptr[held]]] = 0.0
    return free


def _movable(J: sp.csr_matrix, free: np.ndarray) -> np.ndarray:
    # rows with a nonzero entry in a free column (abs(J) @ free > 0, without the sparse copies)
    hit = (J.data != 0) & (free[J.indices] > 0)
    rows = np.repeat(np.arange(J.shape[0]), np.diff(J.indptr))
    return np.unique(rows[hit])


class Candidates:
    """The constraints within ``W`` of their bound at the start ``pos``, and which are linearised.

    Parameters
    ----------
    robot : Robot
    pos : ndarray (n, 3), metres
        The step's start.
    constraints : ConstraintOptions
    activation : float
        Rows with ``g < activation`` (m or rad) are linearised from the first round.
    margin : float
        The cuts' margin (m or rad).
    timings : dict
        ``timings["constraints"]`` accumulates the evaluations' seconds.
    """

    def __init__(
        self,
        robot: Robot,
        pos: np.ndarray,
        constraints: ConstraintOptions,
        activation: float,
        margin: float,
        timings: dict,
    ) -> None:
        self.robot, self.pos, self.constraints = robot, pos, constraints
        self.activation, self.margin, self.timings = activation, margin, timings
        self.cs: ConstraintSet | None = None
        self.W = activation
        self.linearised: set[tuple] = set()

    def evaluate(self, W: float) -> None:
        """(Re)build the set with window ``W``: one broad phase at the start."""
        t0 = time.perf_counter()
        self.W = W
        self.cs = evaluate_constraints(self.robot, self.pos, self.constraints, within=W)
        self.timings["constraints"] += time.perf_counter() - t0

    def covers(self, need: float) -> bool:
        """Whether rows outside the set stay above ``activation`` over a motion of ``need`` metres."""
        return self.cs is not None and need < self.W - self.activation

    def refresh(self, need: float) -> None:
        """Widen the window to ``activation + 1.5 need + margin`` for a motion of ``need`` metres."""
        self.evaluate(self.activation + 1.5 * need + self.margin)

    def linearise_new(self, free: np.ndarray) -> np.ndarray:
        """Rows with ``g < activation`` that can move and are not yet linearised (marked now)."""
        cs = self.cs
        assert cs is not None
        near = np.flatnonzero(cs.values < self.activation)
        near = near[_movable(take_rows(cs.jacobian, near), free)]
        new = [i for i in near if row_key(cs, int(i)) not in self.linearised]
        idx = np.asarray(new, dtype=np.int64)
        self.linearised.update(row_key(cs, int(i)) for i in idx)
        return idx


def trial_violations(
    robot: Robot, cand: ConstraintSet, p_new: np.ndarray, constraints: ConstraintOptions, exhaustive: bool
) -> tuple[sp.csr_matrix, np.ndarray, list[str], np.ndarray | None]:
    """The constraints violated at a trial point ``p_new`` (n, 3).

    Every constraint when ``exhaustive``, else the candidates exactly (the others are
    certified by the motion bound). Returns ``(J (k, 3n), g (k,), labels, g_cand)`` where
    ``g_cand`` holds all candidates' values at ``p_new`` (``None`` when exhaustive).
    """
    if exhaustive:
        cs = evaluate_constraints(robot, p_new, constraints, within=-TOL.step_violation)
        return cs.jacobian, cs.values, [cs.describe(i) for i in range(len(cs))], None
    g_all, J_all = evaluate_subset(robot, cand, p_new, constraints.terrain)
    bad = np.flatnonzero(g_all < -TOL.step_violation)
    return take_rows(J_all, bad), g_all[bad], [cand.describe(int(i)) for i in bad], g_all


def active_names(
    slack: np.ndarray, n_rate: int, m: int, vmax: float | None, labels: list[str], margin: float
) -> list[str]:
    """Sorted names of the rows active at the solution (``slack`` of ``[rate rows; cuts]``, m)."""
    names = []
    for r in np.flatnonzero(slack >= -TOL.step_active * max(1.0, margin * 1e3)):
        if r < n_rate:
            names.append(f"rate limit actuator {int(r) % m} ({'+' if r < m else '-'}{vmax:g} m/s)")
        else:
            names.append(labels[int(r) - n_rate])
    return sorted(set(names))
