"""larkit.step.next_config (Algorithm 1): optimum, feasibility at the end and along the step,
infeasibility reports, rate limits, tracking, sigma_min; the fast path against general solvers."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.constraints import ConstraintKind, ConstraintOptions, ConstraintSet, evaluate_constraints
from larkit.constraints.subset import evaluate_subset
from larkit.errors import InputError, SolverError
from larkit.kinematics import com_matrix, contact_matrix, rigidity_matrix
from larkit.objectives import Formation, MinRate, SparseRate, Tracking
from larkit.robots import get_robot
from larkit.step import StepOptions, next_config
from larkit.step.certify import certify_segment
from larkit.step.sigma import held_rows, sigma_min, sigma_min_gradient

_spec = importlib.util.spec_from_file_location("bench_step", Path(__file__).parents[1] / "benchmarks" / "bench_step.py")
assert _spec is not None and _spec.loader is not None
bench_step = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_step)

ATOL = 1e-9  # a returned ok step may be off a bound by round-off only


@pytest.fixture(scope="module")
def pyramid():
    return get_robot("pyramid34")


def contacts_and_com(robot, positions, v_cm):
    ground = np.flatnonzero(positions[:, 2] < 1e-9)
    C = contact_matrix(robot.n_vertices, ground, "xyz")
    A = sp.vstack([C, com_matrix(robot.masses)], format="csr")
    return A, np.concatenate([np.zeros(C.shape[0]), v_cm])


def instance(robot, seed):
    """A feasible start a little off the nominal shape, contacts on the ground, a random v_cm."""
    rng = np.random.default_rng(seed)
    pos = robot.positions.copy()
    up = pos[:, 2] > 1e-9
    pos[up] += 0.04 * rng.normal(size=(int(up.sum()), 3))
    pos[up, 2] = np.maximum(pos[up, 2], 0.05)
    assert len(evaluate_constraints(robot, pos, within=0.0)) == 0
    v = rng.normal(size=3) * np.array([0.3, 0.3, 0.05])
    return pos, *contacts_and_com(robot, pos, v)


def tight(robot, pos, slack=0.003):
    """The same robot with max_length just above its longest actuator: active at once."""
    from larkit.kinematics import lengths

    return robot.with_limits(max_length=float(lengths(pos, robot.edges).max()) + slack)


def assert_feasible_along(robot, p0, p1, constraints=ConstraintOptions(), samples=41):  # noqa: B008
    """Independent check: every constraint at densely sampled points of the straight motion."""
    for t in np.linspace(0.0, 1.0, samples):
        cs = evaluate_constraints(robot, p0 + t * (p1 - p0), constraints, within=0.0)
        assert len(cs) == 0 or cs.values.min() >= -ATOL, (t, cs.describe(int(np.argmin(cs.values))))


def walk(robot, pos, A, b, objective, steps, dt=0.1, options=StepOptions()):  # noqa: B008
    out = []
    for _ in range(steps):
        res = next_config(robot, pos, objective, dt, A_eq=A, b_eq=b, options=options)
        out.append((pos, res))
        if not res.ok:
            break
        pos = res.positions
    return out


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("objective", [MinRate(), Formation(1.0), SparseRate()], ids=lambda o: o.name)
def test_matches_plain_cvxpy_step(pyramid, seed, objective) -> None:
    """Same algorithm (paper loop, exhaustive checks, no certification) on cvxpy: same x_dot."""
    pos, A, b = instance(pyramid, seed)
    robot = tight(pyramid, pos)
    res = next_config(robot, pos, objective, 0.1, A_eq=A, b_eq=b, options=StepOptions(certify="off", exhaustive=True))
    ref, _ = bench_step.plain_cvxpy_step(robot, pos, objective, 0.1, A, b)
    assert res.ok == (ref is not None)
    if res.ok:
        if objective.name == "sparse-rate":  # the L1 optimum need not be unique: compare costs
            R = rigidity_matrix(pos, robot.edges)
            assert np.abs(R @ res.x_dot).sum() <= np.abs(R @ ref).sum() * (1 + 1e-5) + 1e-7
        else:
            assert np.max(np.abs(res.x_dot - ref)) <= 1e-5 * max(1.0, float(np.abs(ref).max()))


@pytest.mark.parametrize("seed", range(3))
def test_fast_path_matches_general_backends(pyramid, seed) -> None:
    pos, A, b = instance(pyramid, seed)
    robot = tight(pyramid, pos)
    for p0, res in walk(robot, pos, A, b, MinRate(), 3):
        if not res.ok:
            break
        for backend in ("clarabel", "daqp"):
            other = next_config(robot, p0, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(backend=backend))
            assert other.ok
            assert np.allclose(other.x_dot, res.x_dot, atol=1e-6)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("objective", [MinRate(), Formation(0.9), SparseRate()], ids=lambda o: o.name)
def test_ok_steps_feasible_at_end_and_along(pyramid, seed, objective) -> None:
    pos, A, b = instance(pyramid, seed)
    robot = tight(pyramid, pos, slack=0.01)
    steps = walk(robot, pos, A, b, objective, 6)
    n_ok = 0
    frames, rates = [pos], []
    for p0, res in steps:
        if res.ok:
            n_ok += 1
            assert np.allclose(A @ res.x_dot, b, atol=1e-8)
            assert_feasible_along(robot, p0, res.positions, samples=21)
            assert np.all(np.abs(res.L_dot) <= robot.limits.rate_limit + 1e-9)
            assert np.allclose(res.L_dot, rigidity_matrix(p0, robot.edges) @ res.x_dot)
            assert res.min_clearance >= robot.limits.diameter - 1e-6
            frames.append(res.positions)
            rates.append(res.L_dot)
        else:
            assert np.array_equal(res.positions, p0) and res.reason
    assert n_ok >= 3
    # The project's independent checker on the trajectory of the ok steps.
    from larkit.check import check_trajectory
    from larkit.trajectory import Trajectory

    lim = robot.limits
    traj = Trajectory(
        positions=np.array(frames),
        edges=robot.edges,
        time=0.1 * np.arange(len(frames)),
        min_length=lim.min_length,
        max_length=lim.max_length,
        diameter=lim.diameter,
        length_rates=np.array([*rates, np.zeros(robot.n_edges)]),
        rate_limit=lim.rate_limit,
    )
    report = check_trajectory(traj)
    assert report.ok, [r for r in report.results if not r.ok]


@pytest.mark.parametrize("seed", range(2))
def test_sweep_certifier_agrees(pyramid, seed) -> None:
    """certify="sweep" (the constraint layer's certifier) accepts the same steps; both bounds
    on the clearance are lower bounds of the sampled minimum distance."""
    pos, A, b = instance(pyramid, seed)
    robot = tight(pyramid, pos, slack=0.01)
    for p0, res in walk(robot, pos, A, b, MinRate(), 3):
        assert res.ok
        sw = next_config(robot, p0, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(certify="sweep"))
        assert sw.ok and np.allclose(sw.x_dot, res.x_dot, atol=1e-9)
        d = (
            min(
                float(
                    evaluate_constraints(robot, p0 + t * (res.positions - p0), within=1.0).min_by_kind()[
                        ConstraintKind.CLEARANCE
                    ][0]
                )
                for t in np.linspace(0, 1, 11)
            )
            + robot.limits.diameter
        )
        assert res.min_clearance <= d + 1e-9 and sw.min_clearance <= d + 1e-6


def test_rounds_add_violated_constraints(pyramid) -> None:
    """Starting just inside max length, the step must add the length rows and keep the margin."""
    pos, A, b = instance(pyramid, 0)
    robot = tight(pyramid, pos, slack=0.001)
    res = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
    assert res.ok and any("max length" in a for a in res.active)
    cs = evaluate_constraints(robot, res.positions, within=1.0)
    assert cs.values.min() >= -ATOL
    loose = next_config(pyramid, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
    assert not np.allclose(loose.x_dot, res.x_dot, atol=1e-6)  # the constraint changed the step


def test_rate_limit_option_overrides_robot(pyramid) -> None:
    pos, A, b = instance(pyramid, 1)
    for limit in (0.05, 0.2):
        res = next_config(pyramid, pos, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(rate_limit=limit))
        if res.ok:
            assert np.all(np.abs(res.L_dot) <= limit + 1e-9)
            assert any("rate limit" in a for a in res.active) or np.abs(res.L_dot).max() < limit
        else:
            assert "rate limit" in res.reason


def test_infeasible_equalities_reported(pyramid) -> None:
    """Every vertex held and a CoM velocity asked: no motion exists; reported, not raised."""
    n = pyramid.n_vertices
    C = contact_matrix(n, np.arange(n), "xyz")
    A = sp.vstack([C, com_matrix(pyramid.masses)])
    b = np.concatenate([np.zeros(3 * n), [0.1, 0.0, 0.0]])
    res = next_config(
        pyramid, pyramid.positions, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(backend="clarabel")
    )
    assert res.status == "infeasible" and not res.ok
    assert np.array_equal(res.positions, pyramid.positions) and np.all(res.x_dot == 0)
    assert any("A_eq" in s for s in res.involved)


def test_infeasible_rate_limit_reported(pyramid) -> None:
    pos, A, b = instance(pyramid, 2)
    b = b.copy()
    b[-3:] = [2.0, 0.0, 0.0]  # far faster than 0.87 m/s actuators allow with 15 feet held
    res = next_config(pyramid, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
    assert res.status == "infeasible"
    assert "rate limit" in res.reason and "actuator rate limits" in res.involved


def test_solver_failure_becomes_infeasible(pyramid, monkeypatch) -> None:
    import larkit.step.rounds as step

    def broken(*args, **kwargs):
        raise SolverError("backend exploded")

    monkeypatch.setattr(step, "solve_qp", broken)
    pos, A, b = instance(pyramid, 0)
    res = next_config(pyramid, pos, SparseRate(), 0.1, A_eq=A, b_eq=b)
    assert res.status == "infeasible" and "backend exploded" in res.reason


def test_tracking_feasible_target_is_returned_exactly(pyramid) -> None:
    pos, _, _ = instance(pyramid, 0)
    x_star = np.tile([0.01, -0.02, 0.03], pyramid.n_vertices)  # rigid translation up: feasible
    res = next_config(pyramid, pos, Tracking(x_star), 0.1)
    assert res.ok and res.rounds == 1
    assert np.allclose(res.x_dot, x_star, atol=1e-12, rtol=0)


def test_tracking_into_the_ground_is_stopped(pyramid) -> None:
    pos, _, _ = instance(pyramid, 0)
    x_star = np.tile([0.0, 0.0, -0.5], pyramid.n_vertices)
    res = next_config(pyramid, pos, Tracking(x_star), 0.1)
    assert res.ok and res.positions[:, 2].min() >= -ATOL
    assert any("ground" in a for a in res.active)


def test_custom_objective_protocol(pyramid) -> None:
    class Still:
        name = "still"

        def qp_data(self, robot, positions, R):
            from larkit.objectives import ObjectiveData

            return ObjectiveData(sp.identity(R.shape[1], format="csr"), np.zeros(R.shape[1]))

    dt = 0.1
    res = next_config(pyramid, pyramid.positions, Still(), dt)
    # Only the margin form moves anything: vertices on the ground rise to the margin.
    expect = np.zeros((pyramid.n_vertices, 3))
    expect[pyramid.positions[:, 2] < 1e-9, 2] = 1e-4 / dt
    assert res.ok and np.allclose(res.x_dot, expect.reshape(-1), atol=1e-9)


def test_bad_input(pyramid) -> None:
    with pytest.raises(InputError, match="dt"):
        next_config(pyramid, pyramid.positions, MinRate(), -0.1)
    with pytest.raises(InputError, match="A_eq"):
        next_config(pyramid, pyramid.positions, MinRate(), 0.1, A_eq=np.ones((2, 5)))
    with pytest.raises(InputError, match="b_eq"):
        next_config(pyramid, pyramid.positions, MinRate(), 0.1, A_eq=np.ones((2, 102)), b_eq=np.ones(3))
    with pytest.raises(InputError, match="objective"):
        next_config(pyramid, pyramid.positions, object(), 0.1)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="positions"):
        next_config(pyramid, pyramid.positions[:3], MinRate(), 0.1)
    with pytest.raises(InputError, match="certify"):
        next_config(pyramid, pyramid.positions, MinRate(), 0.1, options=StepOptions(certify="maybe"))


def test_evaluate_subset_matches_constraint_layer(pyramid) -> None:
    pos, _, _ = instance(pyramid, 3)
    cs = evaluate_constraints(pyramid, pos, within=0.3)
    rng = np.random.default_rng(0)
    moved = pos + 0.02 * rng.normal(size=pos.shape)
    g, J = evaluate_subset(pyramid, cs, moved, None)
    full = evaluate_constraints(pyramid, moved, within=np.inf)
    index = {(int(k), *map(int, m)): i for i, (k, m) in enumerate(zip(full.kind, full.members, strict=True))}
    rows = [index[(int(k), *map(int, m))] for k, m in zip(cs.kind, cs.members, strict=True)]
    assert np.allclose(g, full.values[rows], atol=1e-12)
    assert np.allclose(J.toarray(), full.jacobian[rows].toarray(), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_certifier_is_conservative(pyramid, seed) -> None:
    """The certified minima never exceed densely sampled minima of the same motion."""
    rng = np.random.default_rng(seed)
    pos, _, _ = instance(pyramid, seed)
    p1 = pos + 0.08 * rng.normal(size=pos.shape)
    W = 0.5
    cand = evaluate_constraints(pyramid, pos, within=W)
    cert = certify_segment(pyramid, pos, p1, cand, within=W, terrain=None, ground=True, clearance=True)
    sampled: dict = {}
    no_clearance = ConstraintOptions(clearance=False)
    for t in np.linspace(0, 1, 101):
        p = pos + t * (p1 - pos)
        cs = evaluate_constraints(pyramid, p, no_clearance, within=np.inf)  # O(m): every row
        near = evaluate_constraints(pyramid, p, within=W)  # clearance rows below W
        for kind, (v, _) in [*cs.min_by_kind().items(), *near.min_by_kind().items()]:
            sampled[kind] = min(sampled.get(kind, np.inf), v)
    for kind, bound in cert.minima.items():
        assert bound <= sampled.get(kind, W) + 1e-9, kind
    assert cert.ok == all(v >= 0 for v in cert.minima.values()) or not cert.ok


def test_sigma_min_gradient_finite_differences() -> None:
    robot = get_robot("fig2-minimal")
    rng = np.random.default_rng(0)
    pos = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
    A = contact_matrix(robot.n_vertices, np.array([0, 1, 2]), ["xyz", "yz", "z"])

    def sig(p):
        return sigma_min(sp.vstack([rigidity_matrix(p, robot.edges), held_rows(A, A.shape[1])], format="csr"))

    _, u, v = sig(pos)
    g = sigma_min_gradient(pos, robot.edges, u, v)
    d = rng.normal(size=pos.shape)
    h = 1e-6
    fd = (sig(pos + h * d)[0] - sig(pos - h * d)[0]) / (2 * h)
    assert np.isclose(g @ d.reshape(-1), fd, rtol=1e-5, atol=1e-8)


def test_sigma_min_reported_and_kept() -> None:
    robot = get_robot("fig2-minimal")
    robot = robot.with_limits(min_length=0.01, max_length=100.0)
    A = contact_matrix(robot.n_vertices, np.array([0, 1, 2]), ["xyz", "yz", "z"])

    def sig(p):
        return sigma_min(sp.vstack([rigidity_matrix(p, robot.edges), A], format="csr"))

    s0, u, v = sig(robot.positions)
    g = sigma_min_gradient(robot.positions, robot.edges, u, v)
    x_star = -g / np.linalg.norm(g)  # steepest descent of sigma_min: towards losing rigidity
    cons = ConstraintOptions(ground=False, clearance=False)
    dt = 0.05
    free = next_config(
        robot,
        robot.positions,
        Tracking(x_star),
        dt,
        A_eq=A,
        constraints=cons,
        options=StepOptions(min_singular_value=2 * s0, certify="off"),
    )
    assert free.ok and free.sigma_min == pytest.approx(s0) and "sigma_min" in free.message
    s_free = sig(free.positions)[0]
    assert s_free < s0
    floor = s0 - 0.5 * (s0 - s_free)
    kept = next_config(
        robot,
        robot.positions,
        Tracking(x_star),
        dt,
        A_eq=A,
        constraints=cons,
        options=StepOptions(min_singular_value=floor, keep_singular_value=True, certify="off"),
    )
    assert kept.ok and "smallest singular value of H" in kept.active
    # linearised constraint: holds to first order in the step (second-order error ~ dt^2)
    assert sig(kept.positions)[0] >= floor - 10 * dt**2 * (s0 - s_free)
    assert sig(kept.positions)[0] > s_free


def test_joint_angles_and_stepped_terrain(pyramid) -> None:
    """The exhaustive path (angle constraints on) and a non-linear terrain (a smoothed step):
    ok steps satisfy every constraint at the end and along the motion."""
    from larkit.terrain import Step

    terrain = Step(height_m=0.02, position=0.5, direction=(1.0, 0.0), ramp=0.2)
    robot = pyramid.with_limits(min_angle=0.3)
    pos = robot.positions.copy()
    pos[:, 2] += terrain.height(pos[:, :2]) + 1e-3  # everything just above the terrain
    cons = ConstraintOptions(terrain=terrain)
    assert len(evaluate_constraints(robot, pos, cons, within=0.0)) == 0
    x_star = np.tile([0.0, 0.0, -0.2], robot.n_vertices)  # press down onto the terrain
    p0 = pos
    for _ in range(3):
        res = next_config(robot, p0, Tracking(x_star), 0.05, constraints=cons)
        assert res.ok, res.message
        assert any("ground" in a for a in res.active)
        assert_feasible_along(robot, p0, res.positions, cons, samples=21)
        p0 = res.positions


@pytest.mark.parametrize("seed", range(2))
def test_candidate_set_matches_exhaustive_checks(pyramid, seed) -> None:
    """The start's candidate set plus the motion bound gives the same steps as re-evaluating
    every constraint at every trial point (the paper's loop)."""
    pos, A, b = instance(pyramid, seed)
    robot = tight(pyramid, pos, slack=0.005)
    for p0, res in walk(robot, pos, A, b, MinRate(), 4):
        ex = next_config(robot, p0, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(exhaustive=True))
        assert ex.status == res.status
        if res.ok:
            assert np.allclose(ex.x_dot, res.x_dot, atol=1e-7)


@pytest.mark.parametrize(
    "name", ["tetrahedron", "octahedron", "braced-cube", "fig2-nonrigid", "fig2-degenerate", "octet-2x1x1"]
)
def test_catalogue_random_targets_never_raise(name) -> None:
    """Random tracking targets on the reference robots (flexible and degenerate ones too):
    the step never raises, an ok step is feasible at its end and along it, an infeasible
    one leaves the robot where it was."""
    robot = get_robot(name)
    rng = np.random.default_rng(7)
    pos = robot.positions - np.array([0.0, 0.0, robot.positions[:, 2].min()])  # resting on z = 0
    assert len(evaluate_constraints(robot, pos, within=0.0)) == 0  # every reference robot starts feasible
    for _ in range(4):
        x_star = rng.normal(size=3 * robot.n_vertices) * 0.5
        res = next_config(robot, pos, Tracking(x_star), 0.05)
        if res.ok:
            assert_feasible_along(robot, pos, res.positions, samples=11)
            pos = res.positions
        else:
            assert res.reason and np.array_equal(res.positions, pos)
        assert np.all(np.isfinite(res.x_dot))
    # And the infeasible branch for certain: contradictory equalities on vertex 0's x.
    A = sp.csr_matrix(([1.0, 1.0], ([0, 1], [0, 0])), shape=(2, 3 * robot.n_vertices))
    res = next_config(robot, pos, Tracking(x_star), 0.05, A_eq=A, b_eq=np.array([0.0, 1.0]))
    assert not res.ok and res.status == "infeasible" and res.reason
    assert np.array_equal(res.positions, pos) and np.all(np.isfinite(res.x_dot))


def test_factor_cache_gives_the_same_steps() -> None:
    """Reusing the previous factorisation (CG preconditioner) changes nothing but speed."""
    from larkit.qp.schur import DENSE_MAX
    from larkit.robots import octet_lattice
    from larkit.step import FactorCache

    robot = octet_lattice(4, 4, 3)
    ground = np.flatnonzero(robot.positions[:, 2] < 1e-9)
    assert 3 * (robot.n_vertices - ground.size) > DENSE_MAX  # the sparse path
    A, b = contacts_and_com(robot, robot.positions, np.array([0.2, 0.05, 0.0]))
    cache = FactorCache()
    pos = robot.positions
    for _ in range(3):
        plain = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
        cached = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b, options=StepOptions(factor_cache=cache))
        assert plain.ok and cached.ok
        assert np.allclose(cached.x_dot, plain.x_dot, atol=1e-8)
        pos = plain.positions
    assert cache.stats["reuses"] >= 2 and cache.stats["cg_iterations"] > 0


class _MinRateCOO:
    """MinRate with P from the COO build (the path the cached pattern replaced)."""

    name = "min-rate-coo"

    def qp_data(self, robot, positions, R):
        from larkit.objectives import DEFAULT_EPS, ObjectiveData, _gram_plus_eps

        return ObjectiveData(_gram_plus_eps(R, DEFAULT_EPS), np.zeros(R.shape[1]))


@pytest.mark.parametrize("seed", range(6))
def test_step_fast_paths_match_coo_assembly(pyramid, seed) -> None:
    """The step with the cached P pattern, direct CSR construction and LAPACK Cholesky gives
    the step with P built through COO: same status, rounds and x_dot to 1e-12 (seeded random
    starts, some with the actuator lengths active)."""
    pos, A, b = instance(pyramid, 100 + seed)
    robot = tight(pyramid, pos) if seed % 2 else pyramid
    a = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
    ref = next_config(robot, pos, _MinRateCOO(), 0.1, A_eq=A, b_eq=b)
    assert a.status == ref.status and a.rounds == ref.rounds
    assert np.max(np.abs(a.x_dot - ref.x_dot)) <= 1e-12


def test_evaluate_subset_zero_length_actuator_is_finite(pyramid) -> None:
    """A zero-length actuator gets the constraint layer's guard (u = 0), not a NaN row."""
    pos = pyramid.positions.copy()
    i, j = (int(v) for v in pyramid.edges[0])
    pos[i] = pos[j]
    full = evaluate_constraints(pyramid, pos, ConstraintOptions(clearance=False), within=np.inf)
    rows = np.flatnonzero(full.kind <= int(ConstraintKind.MAX_LENGTH))
    cs = ConstraintSet(full.values[rows], full.jacobian[rows], full.kind[rows], full.members[rows], full.edges)
    g, J = evaluate_subset(pyramid, cs, pos, None)
    assert np.all(np.isfinite(g)) and np.all(np.isfinite(J.data))
    assert np.array_equal(g, full.values[rows])
    assert np.array_equal(J.toarray(), full.jacobian[rows].toarray())
