"""The constraint layer's assembly, clearance and force rows against independent computations.

The unchecked CSR construction's self-test against matrices broken in one way each; the
clearance block against every pair's distance by brute force; the force rows against the
equilibrium they are functionals of.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import larkit.constraints._block as block


def _wrong(kind: str):
    """An ``_unchecked_csr`` whose matrix is right except in one respect (``kind``)."""

    class Broken(sp.csr_matrix):
        @property
        def shape(self):  # a list: unpacks like the shape, but is not equal to the tuple
            return list(self._shape) if kind == "shape" else self._shape

        def toarray(self, order=None, out=None):
            a = super().toarray(order, out)
            return a + 1.0 if kind == "toarray" else a

        def _matmul_vector(self, other):
            y = super()._matmul_vector(other)
            return y + 1.0 if kind == "matvec" else y

        def transpose(self, axes=None, copy=False):
            t = super().transpose(axes, copy)
            return 2.0 * t if kind == "transpose" else t

    def make(data, indices, indptr, shape):
        if kind == "raise":
            raise AttributeError("scipy moved its internals")
        return Broken((np.asarray(data, float), np.asarray(indices), np.asarray(indptr)), shape=shape)

    return make


def test_fast_path_self_test_accepts_scipy_and_rejects_each_broken_layout(monkeypatch: pytest.MonkeyPatch) -> None:
    assert block._fast_path_works() is True  # the installed scipy: the fast path is valid
    assert block._FAST_OK is True
    for kind in ("raise", "shape", "toarray", "matvec", "transpose"):
        with monkeypatch.context() as mp:
            mp.setattr(block, "_unchecked_csr", _wrong(kind))
            assert block._fast_path_works() is False, kind
    with monkeypatch.context() as mp:  # a faithful replacement passes
        mp.setattr(block, "_unchecked_csr", _wrong("none"))
        assert block._fast_path_works() is True


def _disjoint_min_distance(x: np.ndarray, edges: np.ndarray) -> float:
    """Smallest distance between two actuators sharing no joint, pair by pair (brute force)."""
    from larkit.constraints.segments import _segment_distance_numpy

    best = np.inf
    for a in range(len(edges)):
        for b in range(a + 1, len(edges)):
            if set(edges[a]) & set(edges[b]):
                continue
            p, q, r, w = (x[v][None] for v in (*edges[a], *edges[b]))
            best = min(best, float(_segment_distance_numpy(p, q, r, w).distance[0]))
    return best


@pytest.mark.parametrize("far", [False, True])
def test_min_clearance_against_brute_force(far: bool) -> None:
    """Near pairs (the broad phase at 1 m) and pairs all farther than 1 m (every pair)."""
    from larkit.constraints.clearance import min_clearance

    if far:  # three parallel actuators 1.5 m apart, a fourth continuing one of them
        x = np.array([[0.0, 0, 0], [0, 0, 1], [1.5, 0, 0], [1.5, 0, 1], [0, 1.5, 0], [0, 1.5, 1], [0, 0, 2]])
        edges = np.array([[0, 1], [2, 3], [4, 5], [1, 6]])
    else:
        x = np.random.default_rng(3).uniform(0, 1.5, size=(9, 3))
        edges = np.array([[0, 1], [2, 3], [4, 5], [6, 7], [0, 8], [3, 8]])
    want = _disjoint_min_distance(x, edges)
    assert (want > 1.0) == far
    for d in (0.05, 0.2):
        assert min_clearance(x, edges, d) == pytest.approx(want, rel=0, abs=1e-12)


def test_min_clearance_without_disjoint_actuators_is_inf() -> None:
    from larkit.constraints.clearance import min_clearance

    x = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert min_clearance(x, np.array([[0, 1], [1, 2], [0, 2]]), 0.05) == np.inf


def test_violated_is_strict_at_the_tolerance() -> None:
    """A vertex exactly on the ground (g = 0) is not violated at atol 0; one 1 mm below is."""
    from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
    from larkit.model import ActuatorLimits, Robot

    x = np.array([[0.0, 0, 0], [1, 0, 0.5], [0, 1, 0.5], [0, 0, 1.0]])
    edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    robot = Robot("tet", x, edges, ActuatorLimits(0.5, 2.0, 0.05))
    cs = evaluate_constraints(robot, x, ConstraintOptions(clearance=False))
    ground = cs.of_kind(ConstraintKind.GROUND)
    assert cs.values[ground[0]] == 0.0
    assert cs.violated(0.0).size == 0
    y = x.copy()
    y[0, 2] = -1e-3
    cs = evaluate_constraints(robot, y, ConstraintOptions(clearance=False))
    assert cs.violated(0.0).tolist() == [ground[0]]
    assert cs.violated(1e-3).size == 0 and cs.violated(0.999e-3).tolist() == [ground[0]]


def test_with_held_contacts_names_the_fully_held_vertices() -> None:
    from larkit.constraints import ConstraintOptions, ForceOptions
    from larkit.constraints.forces import with_held_contacts

    opts = ConstraintOptions(forces=ForceOptions(mu=0.3))
    free = np.ones((5, 3))
    free[1] = 0.0  # held in x, y and z
    free[3] = 0.0
    free[4, 2] = 0.0  # held in z only: not a contact
    out = with_held_contacts(opts, free.reshape(-1))
    assert out.forces.contacts == (1, 3)
    assert out.forces.mu == 0.3 and out.ground == opts.ground  # the rest unchanged
    assert opts.forces.contacts is None  # a copy, the input untouched
    assert with_held_contacts(opts, np.ones(15)) is opts  # nothing held (a morph): as given


def test_describe_force_names_each_quantity() -> None:
    from larkit.constraints.forces import (
        FORCE_COMPRESSION,
        FORCE_FRICTION,
        FORCE_NORMAL,
        FORCE_RIGID,
        FORCE_TENSION,
        describe_force,
    )

    def name(k: int) -> str:
        return f"<{k}>"

    assert describe_force(np.array([FORCE_COMPRESSION, 4, -1]), name) == "compression limit actuator <4>"
    assert describe_force(np.array([FORCE_TENSION, 7, -1]), name) == "tension limit actuator <7>"
    assert describe_force(np.array([FORCE_FRICTION, 2, 5]), name) == "friction cone at contact vertex 2 (facet 5)"
    assert describe_force(np.array([FORCE_NORMAL, 3, -1]), name) == "contact vertex 3 must push (f_n >= 0)"
    assert (
        describe_force(np.array([FORCE_RIGID, -1, -1]), name)
        == "statics: the framework with its contacts is not infinitesimally rigid"
    )


def _tripod_on(terrain) -> tuple:
    """A tetrahedron standing on its base triangle, the base on ``terrain``, apex above."""
    from larkit.model import ActuatorLimits, Robot

    base = np.array([[np.cos(a), np.sin(a), 0.0] for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3)])
    base[:, 2] = terrain.height(base[:, :2])
    apex = np.array([0.1, -0.05, float(base[:, 2].mean()) + 1.2])
    pos = np.vstack([base, apex])
    edges = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])
    lim = ActuatorLimits(0.1, 5.0, 0.01, max_compression=100.0, max_tension=50.0)
    return Robot("tripod", pos, edges, lim, np.array([1.0, 1.0, 1.0, 3.0])), pos


def test_force_rows_on_a_slope_use_its_contacts_and_normals() -> None:
    """On a slope the contacts are the vertices on it and each normal row is ``f . n / W_c``
    with ``n`` the slope's normal (not ``+z``); each friction facet bounds the exact cone."""
    from larkit.constraints import ConstraintKind, ConstraintOptions, ForceOptions, evaluate_constraints
    from larkit.constraints.forces import FORCE_COMPRESSION, FORCE_FRICTION, FORCE_NORMAL, FORCE_TENSION
    from larkit.statics import solve_statics
    from larkit.terrain import Slope

    slope = Slope((0.25, -0.1), 0.3)
    robot, pos = _tripod_on(slope)
    n = np.array([-0.25, 0.1, 1.0]) / np.linalg.norm([-0.25, 0.1, 1.0])
    mu = 0.6
    opts = ConstraintOptions(clearance=False, terrain=slope, forces=ForceOptions(mu=mu))
    cs = evaluate_constraints(robot, pos, opts)
    rows = cs.of_kind(ConstraintKind.FORCE)
    g, mem = cs.values[rows], cs.members[rows]
    s = solve_statics(robot, pos, [0, 1, 2], normals=np.tile(n, (3, 1)))
    f = s.contact_force[[0, 1, 2]]
    Wc = s.weight / 3
    assert abs(f @ n).min() > 1.0  # the feet carry the weight
    fn = f @ n
    nrm = mem[:, 0] == FORCE_NORMAL
    assert mem[nrm, 1].tolist() == [0, 1, 2]
    np.testing.assert_allclose(g[nrm], fn / Wc, rtol=0, atol=1e-9)
    assert not np.allclose(g[nrm], f[:, 2] / Wc, rtol=0, atol=1e-6)  # +z would differ
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    exact = (mu * fn - ft) / Wc
    fr = mem[:, 0] == FORCE_FRICTION
    for j in range(3):
        facets = g[fr & (mem[:, 1] == j)]
        assert facets.size == 8
        assert facets.min() <= exact[j] + 1e-9
        assert facets.min() >= exact[j] - mu * fn[j] * (1 - np.cos(np.pi / 8)) / Wc - 1e-9
    # each facet i is the documented row: (mu cos(pi/F) f_n - f_t . (cos a_i t1 + sin a_i t2)) / W_c,
    # a_i = 2 pi i / F, with the tangents t1 = n x e_x / |n x e_x| and t2 = n x t1
    t1 = np.cross(n, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    a = 2 * np.pi * np.arange(8) / 8
    for j in range(3):
        want = (mu * np.cos(np.pi / 8) * fn[j] - (f[j] @ t1) * np.cos(a) - (f[j] @ t2) * np.sin(a)) / Wc
        sel = fr & (mem[:, 1] == j)
        assert mem[sel, 2].tolist() == list(range(8))
        np.testing.assert_allclose(g[sel], want, rtol=0, atol=1e-9)
    assert mem[nrm, 2].tolist() == [-1, -1, -1]
    # friction and pressure each on their own
    for friction, pressure in ((True, False), (False, True)):
        o = ConstraintOptions(
            clearance=False, terrain=slope, forces=ForceOptions(mu=mu, friction=friction, pressure=pressure)
        )
        c2 = evaluate_constraints(robot, pos, o)
        kinds = c2.members[c2.of_kind(ConstraintKind.FORCE), 0]
        assert np.count_nonzero(kinds == FORCE_FRICTION) == (24 if friction else 0)
        assert np.count_nonzero(kinds == FORCE_NORMAL) == (3 if pressure else 0)
    comp = mem[:, 0] == FORCE_COMPRESSION
    np.testing.assert_allclose(g[comp], 1 + s.axial_force / 100.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(g[mem[:, 0] == FORCE_TENSION], 1 - s.axial_force / 50.0, rtol=0, atol=1e-9)
    # the Jacobian has the state's width (3 n columns) and matches central differences
    J = cs.jacobian[rows].toarray()
    assert J.shape == (rows.size, 3 * robot.n_vertices)
    v = np.random.default_rng(0).normal(size=pos.shape)
    v[:3] = 0.0  # the feet stay on the slope (contacts found as the vertices on it)
    h = 1e-6

    def vals(x):
        c = evaluate_constraints(robot, x, opts)
        return c.values[c.of_kind(ConstraintKind.FORCE)]

    np.testing.assert_allclose(J @ v.reshape(-1), (vals(pos + h * v) - vals(pos - h * v)) / (2 * h), atol=1e-5)


def test_force_rows_with_no_contacts_given_are_one_violated_row() -> None:
    from larkit.constraints import ConstraintKind, ConstraintOptions, ForceOptions, evaluate_constraints
    from larkit.constraints.forces import FORCE_RIGID
    from larkit.terrain import Slope

    robot, pos = _tripod_on(Slope((0.0, 0.0), 0.0))
    cs = evaluate_constraints(robot, pos, ConstraintOptions(clearance=False, forces=ForceOptions(contacts=())))
    rows = cs.of_kind(ConstraintKind.FORCE)
    assert cs.values[rows].tolist() == [-1.0] and cs.members[rows[0], 0] == FORCE_RIGID


def _well_formed(J: sp.csr_matrix, rows: int, cols: int) -> None:
    assert J.shape == (rows, cols)
    J.check_format(full_check=True)  # scipy's own validation of the arrays
    assert J.indptr[-1] == J.indices.size == J.data.size


def test_force_rows_members_and_jacobian_by_case() -> None:
    """Each case's FORCE rows have the documented members ``(quantity, edge or vertex,
    facet)`` (int64, -1 where unused) and the assembled Jacobian is a valid (k, 3n) matrix:
    limits only; friction and pressure off; a flexible support (one row, no gradient); a
    tip with unilateral contacts (no rows); unilateral contacts of which one lifts and the
    rest still carry it (rows of the carrying contacts)."""
    from larkit.constraints import ConstraintKind, ConstraintOptions, ForceOptions, evaluate_constraints
    from larkit.constraints.forces import FORCE_COMPRESSION, FORCE_NORMAL, FORCE_RIGID, FORCE_TENSION
    from larkit.robots import get_robot
    from larkit.statics import solve_statics

    cube = get_robot("braced-cube").with_limits(max_compression=500.0, max_tension=400.0)
    feet = tuple(int(v) for v in np.flatnonzero(cube.positions[:, 2] < 1e-9))
    m, N = cube.n_edges, 3 * cube.n_vertices

    def force_rows(pos, **kw):
        cs = evaluate_constraints(cube, pos, ConstraintOptions(clearance=False, forces=ForceOptions(**kw)))
        _well_formed(cs.jacobian, len(cs), N)
        assert cs.members.dtype == np.int64
        assert cs.members.shape == (len(cs), 3) and cs.kind.shape == (len(cs),)
        rows = cs.of_kind(ConstraintKind.FORCE)
        return cs.values[rows], cs.members[rows], cs

    g, mem, cs = force_rows(cube.positions, contacts=feet, friction=False, pressure=False)
    s = solve_statics(cube, cube.positions, feet)
    rows = cs.of_kind(ConstraintKind.FORCE)
    a, b = cube.edges[2]
    assert cs.describe(int(rows[2])) == f"compression limit actuator 2 ({a}-{b})"
    assert cs.describe(int(rows[m + 2])) == f"tension limit actuator 2 ({a}-{b})"
    assert mem.tolist() == [[FORCE_COMPRESSION, k, -1] for k in range(m)] + [[FORCE_TENSION, k, -1] for k in range(m)]
    np.testing.assert_allclose(g, np.concatenate([1 + s.axial_force / 500.0, 1 - s.axial_force / 400.0]), atol=1e-12)

    # the options' gravity is the statics': every force scales with it
    g_moon, _, _ = force_rows(cube.positions, contacts=feet, friction=False, pressure=False, gravity=1.62)
    s_moon = solve_statics(cube, cube.positions, feet, gravity=1.62)
    np.testing.assert_allclose(s_moon.axial_force, s.axial_force * 1.62 / 9.81, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g_moon[:m], 1 + s_moon.axial_force / 500.0, atol=1e-12)

    # no limits, no friction, no pressure: no FORCE rows at all
    free = get_robot("braced-cube")
    assert free.limits.max_compression is None and free.limits.max_tension is None
    opts = ConstraintOptions(clearance=False, forces=ForceOptions(contacts=feet, friction=False, pressure=False))
    cs = evaluate_constraints(free, free.positions, opts)
    assert cs.of_kind(ConstraintKind.FORCE).size == 0
    _well_formed(cs.jacobian, len(cs), N)
    assert cs.members.dtype == np.int64 and cs.members.shape == (len(cs), 3)

    # within below every force row's value: none is kept (the force block's empty case)
    opts = ConstraintOptions(forces=ForceOptions(contacts=feet))
    full = evaluate_constraints(cube, cube.positions, opts)
    gmin = float(full.values[full.of_kind(ConstraintKind.FORCE)].min())
    assert gmin > 0.01
    for within in (0.5 * gmin, 1e-3):
        cs = evaluate_constraints(cube, cube.positions, opts, within=within)
        _well_formed(cs.jacobian, len(cs), N)
        assert cs.members.dtype == np.int64 and cs.members.shape == (len(cs), 3)
        assert cs.of_kind(ConstraintKind.FORCE).size == 0 and np.all(cs.values < within)

    g, mem, cs = force_rows(cube.positions, contacts=feet[:1])  # one foot cannot hold it
    assert g.tolist() == [-1.0] and mem.tolist() == [[FORCE_RIGID, -1, -1]]
    assert np.all(cs.jacobian[cs.of_kind(ConstraintKind.FORCE)].toarray() == 0.0)

    tipped = cube.positions.copy()
    tipped[:, 0] += 2.0 * tipped[:, 2]  # CoM far past the feet: it tips, a roll
    g, mem, _ = force_rows(tipped, contacts=feet, contact_model="unilateral")
    assert g.size == 0 and mem.shape == (0, 3)

    leaning = cube.positions.copy()
    leaning[:, 0] += 0.7 * leaning[:, 2]  # one foot would pull: it lifts, the other three carry
    s = solve_statics(cube, leaning, feet, contact_model="unilateral")
    assert s.rigid and len(s.lifted) == 1
    g, mem, _ = force_rows(leaning, contacts=feet, contact_model="unilateral")
    carrying = sorted(set(feet) - {int(v) for v in s.lifted})
    nrm = mem[:, 0] == FORCE_NORMAL
    assert mem[nrm, 1].tolist() == carrying
    np.testing.assert_allclose(g[nrm], s.contact_force[carrying, 2] / (s.weight / 3), atol=1e-9)
    assert np.all(g[nrm] > 0)  # the carrying feet push


@pytest.mark.parametrize("jit", [False, True])
def test_length_blocks_of_zero_and_underflowing_actuators_warn_nothing(jit: bool) -> None:
    """A zero-length actuator (0 / 0) and one whose squared length underflows to 0 (x / 0)
    get ``L = 0`` and ``u = 0``, silently: no RuntimeWarning reaches the user."""
    import warnings

    from larkit import kernels
    from larkit.constraints.lengths import length_blocks

    if jit and not kernels.available():
        pytest.skip("numba not installed")
    x = np.array([[0.0, 0, 0], [0, 0, 0], [1e-170, 0, 0], [1.0, 2.0, 2.0]])
    edges = np.array([[0, 1], [2, 0], [0, 3]])
    with kernels.use_jit(jit), warnings.catch_warnings():
        warnings.simplefilter("error")
        lo, hi = length_blocks(x, edges, 0.5, 2.0)
    np.testing.assert_array_equal(lo.values, [-0.5, -0.5, 2.5])
    np.testing.assert_array_equal(hi.values, [2.0, 2.0, -1.0])
    u = np.array([1.0, 2.0, 2.0]) / 3.0
    np.testing.assert_allclose(lo.vals, [[0] * 6, [0] * 6, [*-u, *u]], rtol=0, atol=1e-15)
    assert lo.members.dtype == np.int64 and hi.members.dtype == np.int64


@pytest.mark.parametrize("jit", [False, True])
def test_angle_rows_of_degenerate_joints_warn_nothing(jit: bool) -> None:
    """A zero-length actuator as the first (lower-numbered) or the second actuator of a
    joint's pair: theta = 0 and a zero gradient; a closed joint (theta = 0) and a straight
    one (theta = pi): finite gradients; all silently. The other rows are the arccos angles."""
    import warnings

    from larkit import kernels
    from larkit.constraints.angles import angle_block

    if jit and not kernels.available():
        pytest.skip("numba not installed")
    pos = np.array([[0.0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 1], [2, 0, 0], [-1, 0, 0]])
    edges = np.array([[0, 2], [0, 1], [3, 0], [4, 0], [0, 5]])  # actuator 1 has zero length
    with kernels.use_jit(jit), warnings.catch_warnings():
        warnings.simplefilter("error")
        blk = angle_block(pos, edges, 0.1)
    rows = {tuple(int(v) for v in m): i for i, m in enumerate(blk.members)}
    for pair in ((0, 0, 1), (0, 1, 2), (0, 1, 3), (0, 1, 4)):  # the zero-length actuator second, then first
        i = rows[pair]
        assert blk.values[i] == -0.1 and np.all(blk.vals[i] == 0.0)
    assert blk.values[rows[(0, 0, 2)]] + 0.1 == pytest.approx(np.pi / 2, abs=1e-12)
    assert blk.values[rows[(0, 0, 3)]] == pytest.approx(-0.1, abs=1e-12)  # closed: 2 along 4
    assert blk.values[rows[(0, 0, 4)]] == pytest.approx(np.pi - 0.1, abs=1e-12)  # straight: 2 against 5
    assert np.linalg.norm(blk.vals[rows[(0, 0, 3)]]) > 0.5  # the closed joint opens
    assert np.all(np.isfinite(blk.vals))


def test_all_pairs_of_fewer_than_two_actuators_is_empty() -> None:
    from larkit.constraints.broadphase import all_pairs

    for edges in (np.zeros((0, 2), np.int64), np.array([[0, 1]])):
        pairs = all_pairs(edges)
        assert pairs.shape == (0, 2) and pairs.dtype == np.int64


def test_obstacle_specs_round_trip() -> None:
    """A box's spec builds the same box through the scene reader; a cylinder's spec holds
    its fields as given."""
    import math

    from larkit.constraints.obstacles import Box, Cylinder
    from larkit.scene import _obstacle
    from larkit.terrain import FlatGround

    box = Box((1.0, -2.0, 0.5), (0.2, 3.0, 1.0), math.radians(30.0))
    spec = box.to_spec()
    assert spec == {"type": "box", "center": [1.0, -2.0, 0.5], "size": [0.2, 3.0, 1.0], "yaw_deg": pytest.approx(30.0)}
    again = _obstacle(spec, "scene", "obstacles[0]", FlatGround())
    assert again.center == box.center and again.size == box.size and again.yaw == pytest.approx(box.yaw, abs=1e-15)
    cyl = Cylinder((0.5, 1.5), 0.25, -0.1, 2.0)
    assert cyl.to_spec() == {"type": "cylinder", "center": [0.5, 1.5], "radius": 0.25, "z_lo": -0.1, "z_hi": 2.0}


def test_force_options_refuse_a_zero_friction_and_an_unknown_contact_model() -> None:
    from larkit.constraints import ForceOptions
    from larkit.errors import InputError

    with pytest.raises(InputError, match=r"^--mu: must be a positive number, got 0\.0$"):
        ForceOptions(mu=0.0)
    with pytest.raises(InputError, match=r"^forces.contact_model: expected 'pinned' or 'unilateral', got 'glued'$"):
        ForceOptions(contact_model="glued")
    assert ForceOptions(mu=1e-9).mu == 1e-9


def test_verlet_pairs_through_reuse_outgrowth_and_backoff_equal_the_tree_pairs() -> None:
    """A sequence of calls that reuses the neighbour list (small moves), outgrows it at once
    (a jump), backs off to the trees and rebuilds: every call returns the trees' pairs,
    which hold every pair whose exact distance is below the threshold."""
    from larkit.constraints.broadphase import _VERLET, all_pairs, candidate_pairs
    from larkit.constraints.segments import segment_distance
    from larkit.robots import octet_lattice

    robot = octet_lattice(2, 2, 2)
    e = robot.edges
    pairs = all_pairs(e)
    rng = np.random.default_rng(11)
    x = robot.positions.copy()
    _VERLET.clear()
    # a jump right after the first build (outgrown at once: back off), small moves past the
    # back-off (rebuilt with a wider skin, then reused), a jump (rebuild), small moves (reuse)
    steps = [0.001, 0.5] + [0.001] * 11 + [0.5] + [0.001] * 2
    seen_reuse = seen_backoff = reuse_after_backoff = False
    ea, eb = e[pairs[:, 0]], e[pairs[:, 1]]
    for k, step in enumerate(steps):
        x = x + step * rng.normal(size=x.shape)
        got = candidate_pairs(x, e, 0.2, method="verlet")
        assert np.array_equal(got, candidate_pairs(x, e, 0.2, method="tree")), k
        d = segment_distance(x[ea[:, 0]], x[ea[:, 1]], x[eb[:, 0]], x[eb[:, 1]]).distance
        assert {tuple(p) for p in pairs[d < 0.2]} <= {tuple(p) for p in got}, k
        (st,) = _VERLET.values()
        seen_reuse |= st.uses > 0
        if st.backoff > 0:
            seen_backoff = True
        elif seen_backoff and st.uses > 0:
            reuse_after_backoff = True
    assert seen_reuse and seen_backoff and reuse_after_backoff  # every policy was exercised


def test_incident_pairs_are_remembered_per_graph_and_read_only() -> None:
    from larkit.constraints.angles import _cached_incident_pairs, incident_pairs

    e = np.array([[0, 1], [1, 2], [2, 0], [2, 3]])
    a = _cached_incident_pairs(e)
    assert _cached_incident_pairs(e.copy()) is a  # the same graph: remembered
    assert not a.flags.writeable
    np.testing.assert_array_equal(a, incident_pairs(e))


def test_evaluate_constraints_names_the_bad_coordinate() -> None:
    from larkit.constraints import ConstraintOptions, evaluate_constraints
    from larkit.errors import InputError
    from larkit.model import ActuatorLimits, Robot

    x = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    robot = Robot("tet", x, np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]), ActuatorLimits(0.5, 2.0, 0.05))
    bad = x.copy()
    bad[2, 1] = np.nan
    with pytest.raises(InputError, match=r"^positions\[2\]\[1\]: coordinate is not finite \(nan\)$"):
        evaluate_constraints(robot, bad)
    with pytest.raises(InputError, match=r"^positions: expected shape \(n, 3\), got \(4, 2\)$"):
        evaluate_constraints(robot, x[:, :2])
    with pytest.raises(InputError, match=r"^positions: expected 4 vertices, got 5$"):
        evaluate_constraints(robot, np.zeros((5, 3)))
    with pytest.raises(InputError, match=r"^options.terrain: expected a larkit.terrain.Terrain, got str$"):
        evaluate_constraints(robot, x, ConstraintOptions(terrain="flat"))  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"^within: must be a number or inf, got nan$"):
        evaluate_constraints(robot, x, within=float("nan"))
    for bad_angle in (4.0, np.pi, -0.1, np.inf):  # finite but too large, the excluded end, negative, infinite
        with pytest.raises(InputError, match=r"^min_angle: must be in \[0, pi\) rad, got "):
            evaluate_constraints(robot, x, ConstraintOptions(min_angle=bad_angle))
    assert len(evaluate_constraints(robot, x, ConstraintOptions(min_angle=np.nextafter(np.pi, 0)))) > 0
