"""The sound guard's fast path (``step/sigma_gram.py``, issue 21) against the dense SVD.

The Gram eigen-solve, the configuration cache, Weyl's skip and the lazy cuts must give the
guard the same singular values, the same cuts and the same decisions as the first guard
(dense SVDs everywhere, every cut eager): checked on seeded random frameworks, on
pyramid34's own configurations, and along a real guarded run that rolls.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import larkit.step.driver as driver
import larkit.step.sigma_gram as G
from larkit.kinematics import rigidity_matrix
from larkit.locomotion.contacts import contact_rows
from larkit.locomotion.controller import Controller, LocomotionOptions, place_robot
from larkit.locomotion.paths import WaypointPath
from larkit.locomotion.recovery import RecoveryState
from larkit.robots import get_robot
from larkit.step import sigma as S


def _framework(seed: int, name: str = "pyramid34", scale: float = 0.03):
    robot = get_robot(name)
    rng = np.random.default_rng(seed)
    p = place_robot(robot, None) + scale * rng.standard_normal((robot.n_vertices, 3))
    contacts = np.flatnonzero(p[:, 2] <= np.sort(p[:, 2])[2])  # the three lowest
    return robot, p, contacts


def _svd_reference(p, edges, R, held, cap):
    N = R.shape[1]
    H = np.vstack([R.toarray(), held.toarray()])
    return G.svd_triplets(H, N - 1, cap), G.svd_triplets(R.toarray(), N - 7, cap)


def _check_triplets(fast, ref, A: np.ndarray) -> None:
    assert [len(fast)] == [len(ref)], "the same singular values inside the cap"
    for (s, u, v), (s0, _u0, v0) in zip(fast, ref, strict=True):
        assert s == pytest.approx(s0, rel=1e-9, abs=1e-12)
        assert np.linalg.norm(A @ v - s * u) <= 1e-9 * max(1.0, s)  # a singular pair of A itself
        assert np.linalg.norm(A.T @ u - s * v) <= 1e-8
        assert abs(abs(v @ v0) - 1.0) < 1e-6  # the same vector up to sign (simple values here)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("cap", [0.0, 0.5])
def test_gram_triplets_match_the_dense_svd(seed, cap):
    """Seeded perturbations of pyramid34 (cap 0.5: several triplets, cap 0: the smallest only)."""
    robot, p, contacts = _framework(seed)
    R = rigidity_matrix(p, robot.edges)
    held = contact_rows(robot.n_vertices, contacts)
    G.clear_cache()
    fast_H, fast_R = G.low_triplets_both(p, robot.edges, R, held, cap)
    ref_H, ref_R = _svd_reference(p, robot.edges, R, held, cap)
    _check_triplets(fast_H, ref_H, np.vstack([R.toarray(), held.toarray()]))
    _check_triplets(fast_R, ref_R, R.toarray())
    if cap > 0:
        assert len(fast_H) > 1 and len(fast_R) > 1, "the cap must reach past the smallest"
    # the cuts built from them: the same gradients (up to the sign the vectors share)
    for (_s, u, v), (_, u0, v0) in zip(fast_R, ref_R, strict=True):
        g = S.sigma_min_gradient(p, robot.edges, u, v)
        g0 = S.sigma_min_gradient(p, robot.edges, u0, v0)
        np.testing.assert_allclose(g, g0, atol=1e-7 * np.abs(g0).max())


def test_gram_hands_over_to_the_svd_near_a_mechanism():
    """A flat framework flexes out of its plane: sigma = 0, below the Gram's accuracy: the SVD answers."""
    rng = np.random.default_rng(3)
    n = 14
    p = np.column_stack([rng.standard_normal((n, 2)), np.zeros(n)])
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    edges = np.array(sorted({tuple(sorted((i, int(j)))) for i in range(n) for j in np.argsort(d[i])[1:9]}))
    R = rigidity_matrix(p, edges)
    held = contact_rows(n, np.array([0, 1]))
    assert S._dense_regime(R, held), "tall enough for the Gram path"
    G.clear_cache()
    fast_H, fast_R = G.low_triplets_both(p, edges, R, held, 0.0)
    ref_H, ref_R = _svd_reference(p, edges, R, held, 0.0)
    assert ref_R[0][0] < 1e-12 and ref_H[0][0] < 1e-12
    assert fast_R[0][0] == ref_R[0][0] and fast_H[0][0] == ref_H[0][0]


def test_cache_is_keyed_by_configuration_and_contacts():
    robot, p, contacts = _framework(7)
    R = rigidity_matrix(p, robot.edges)
    G.clear_cache()
    a = G.low_triplets_both(p, robot.edges, R, contact_rows(robot.n_vertices, contacts), 0.0)
    b = G.low_triplets_both(p.copy(), robot.edges, R, contact_rows(robot.n_vertices, contacts[::-1]), 0.0)
    assert a is b, "the same frame (contact rows in another order): one solve"
    c = G.low_triplets_both(p, robot.edges, R, contact_rows(robot.n_vertices, contacts[:2]), 0.0)
    assert c is not a and c[0][0][0] != a[0][0][0]
    q = p.copy()
    q[0, 0] += 1e-9
    d = G.low_triplets_both(q, robot.edges, rigidity_matrix(q, robot.edges), contact_rows(34, contacts), 0.0)
    assert d is not a


@pytest.mark.parametrize("seed", range(6))
def test_weyl_bound_bounds_every_singular_value_change(seed):
    """``||R1 - R0||_2 <= spectral_norm_bound`` and every sigma of R and of [R; C] moves by less."""
    robot, p, contacts = _framework(seed)
    rng = np.random.default_rng(100 + seed)
    q = p + 10.0 ** rng.uniform(-4, -1) * rng.standard_normal(p.shape)
    R0, R1 = rigidity_matrix(p, robot.edges), rigidity_matrix(q, robot.edges)
    D = (R1 - R0).toarray()
    assert np.linalg.norm(D, 2) <= G.spectral_norm_bound(sp.csr_matrix(D)) + 1e-15
    moved = G.weyl_bound(R0, R1)
    C = contact_rows(robot.n_vertices, contacts).toarray()
    for A0, A1 in ((R0.toarray(), R1.toarray()), (np.vstack([R0.toarray(), C]), np.vstack([R1.toarray(), C]))):
        s0, s1 = np.linalg.svd(A0, compute_uv=False), np.linalg.svd(A1, compute_uv=False)
        assert np.max(np.abs(s1 - s0)) <= moved
    # the step's fast path (same CSR pattern) equals the general one
    from larkit.step.structure import static_for

    st = static_for(robot.edges, robot.n_vertices)
    assert G.weyl_bound(st.rigidity(p), st.rigidity(q)) == pytest.approx(moved, rel=1e-12)


def _reference_guard(monkeypatch) -> None:
    """The first guard: dense SVDs, no cache, no Weyl skip, every cut eager."""
    monkeypatch.setattr(G, "low_triplets_both", _svd_reference)
    monkeypatch.setattr(driver, "weyl_bound", lambda R0, R1: float("inf"))
    monkeypatch.setattr(driver, "_lazy", lambda *a: False)


def _guarded_run(floor: float, steps: int):
    """A guarded octet run that rolls: per step (level, rolls, sigmas at the frame, positions)."""
    robot = get_robot("octet-1x1x1")
    start = place_robot(robot, None)
    com = start.mean(axis=0)
    path = WaypointPath("roll", com[None, :2] + np.array([[1.0, 0.0]]), com[:2].copy())
    ctl = Controller(robot, path, LocomotionOptions(speed=0.2, min_sigma=floor), None)
    pos, t, wp, rs = start, 0.0, 0, RecoveryState()
    out = []
    for _ in range(steps):
        rec, rs, stop = ctl.step(pos, t, wp, rs)
        if rec is None:
            out.append(("stop", stop.reason if stop else None))
            break
        out.append((rec.level, rec.n_rolls, rec.sigma_min, rec.sigma_rigidity, rec.positions))
        pos, t = rec.positions, rec.time
        wp = ctl.next_waypoint(pos, wp)
        if wp >= len(path.waypoints):
            break
    return out


def test_fast_guard_takes_the_dense_guards_decisions_along_a_run_that_rolls(monkeypatch):
    """Along 60 steps of a guarded octet run with rolls: the same recovery levels, the same
    rolls, the same sigmas at every frame and the same positions (to the QP's tolerance)."""
    floor = 0.05
    G.clear_cache()
    fast = _guarded_run(floor, 60)
    with monkeypatch.context() as m:
        _reference_guard(m)
        ref = _guarded_run(floor, 60)
    assert len(fast) == len(ref)
    assert sum(f[1] for f in fast if f[0] != "stop") >= 1, "the run must roll"
    for f, r in zip(fast, ref, strict=True):
        assert f[:2] == r[:2]
        if f[0] == "stop":
            continue
        assert f[2] == pytest.approx(r[2], rel=1e-6) and f[3] == pytest.approx(r[3], rel=1e-6)
        np.testing.assert_allclose(f[4], r[4], atol=1e-6)
        assert min(f[2], f[3]) >= floor
