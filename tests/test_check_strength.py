"""The independent checker's strength (issue 22): properties its mutants broke.

Every expected value comes from an independent computation: the constraint layer's own
routes (``larkit.constraints``: segment distances, obstacle distances), dense sampling of
the straight motion, brute force over every pair, or a hand-built frame with a known
violation. Never from the checker's own output.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from larkit.check import CheckReport, check_trajectory
from larkit.check_common import ClassResult, point_segment_distance, segment_pair_distance
from larkit.check_obstacles import obstacle_check, point_distance
from larkit.constraints import segment_distance
from larkit.constraints.obstacles import Box, Cylinder, segment_obstacle_distance
from larkit.errors import InputError
from larkit.scene import scene_from_spec
from larkit.trajectory import Trajectory


def traj(frames, edges, *, dt: float = 0.1, terrain=None, scene=None, **kw) -> Trajectory:
    P = np.asarray(frames, dtype=float)
    return Trajectory(
        positions=P,
        edges=np.asarray(edges, dtype=np.int64),
        time=dt * np.arange(len(P)),
        min_length=kw.pop("min_length", 0.1),
        max_length=kw.pop("max_length", 5.0),
        diameter=kw.pop("diameter", 0.05),
        terrain=None if terrain is None else json.dumps(terrain),
        scene=None if scene is None else json.dumps(scene),
        **kw,
    )


# --- obstacles (check_obstacles.py) ------------------------------------------------------------


def _random_obstacles(rng: np.random.Generator) -> list:
    return [
        Box(tuple(rng.normal(size=3) * 0.3), tuple(0.2 + rng.random(3)), float(rng.uniform(-3, 3))),
        Box(tuple(rng.normal(size=3) * 0.3), tuple(0.2 + rng.random(3)), 0.0),
        Cylinder(tuple(rng.normal(size=2) * 0.3), float(0.1 + rng.random()), -0.4, float(0.1 + rng.random())),
    ]


@pytest.mark.parametrize("seed", range(3))
def test_point_distance_agrees_with_the_constraint_layer(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(400, 3)) * 1.2
    for ob in _random_obstacles(rng):
        ref = segment_obstacle_distance(p, p, ob).distance  # a zero-length segment: a point
        np.testing.assert_allclose(point_distance(p, ob), ref, atol=1e-12)
        # and on a (2, 200, 3) batch: the same numbers, shape kept
        np.testing.assert_allclose(point_distance(p.reshape(2, 200, 3), ob), ref.reshape(2, 200), atol=1e-12)


def test_point_distance_hand_cases() -> None:
    # a box 2 x 4 x 6 at the origin turned by 90 degrees: its x extent is 4, its y extent 2
    box = Box((0.0, 0.0, 0.0), (2.0, 4.0, 6.0), math.pi / 2)
    pts = np.array([[3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0], [0.0, 0.0, 0.0], [3.0, 2.0, 3.0]])
    np.testing.assert_allclose(point_distance(pts, box), [1.0, 1.0, 1.0, 0.0, math.sqrt(2.0)], atol=1e-12)
    cyl = Cylinder((1.0, 0.0), 0.5, 0.0, 2.0)
    pts = np.array([[2.0, 0.0, 1.0], [1.0, 0.0, 3.0], [1.0, 0.0, -0.5], [1.0, 0.2, 1.0], [1.0, 1.5, 3.0]])
    np.testing.assert_allclose(point_distance(pts, cyl), [0.5, 1.0, 0.5, 0.0, math.sqrt(2.0)], atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_obstacle_check_bounds_and_refines_the_exact_distance(seed: int) -> None:
    """``g`` is never above the exact segment-obstacle distance minus the radius, is within
    half the sample spacing of it, and equals it where the pair comes near."""
    rng = np.random.default_rng(seed)
    obstacles = _random_obstacles(rng)
    T, n = 3, 6
    P = rng.normal(size=(T, n, 3)) * 0.9
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [0, 3]])
    diam = 0.04
    g, members = obstacle_check(P, edges, diam, tuple(obstacles))
    m, o = edges.shape[0], len(obstacles)
    assert g.shape == (T, m * o) and members.shape == (m * o, 2)
    near = 0
    for e in range(m):
        for j, ob in enumerate(obstacles):
            assert tuple(members[e * o + j]) == (e, j)
            exact = segment_obstacle_distance(P[:, edges[e, 0]], P[:, edges[e, 1]], ob).distance - diam / 2
            half_gap = 0.5 * np.linalg.norm(P[:, edges[e, 1]] - P[:, edges[e, 0]], axis=1) / 32
            col = g[:, e * o + j]
            assert np.all(col <= exact + 1e-9)
            assert np.all(col >= exact - half_gap - 1e-9)
            close = exact < 1e-3  # the refined pairs (within 1 mm plus a sample gap) come out exact
            near += int(close.sum())
            np.testing.assert_allclose(col[close], exact[close], atol=1e-8)
    assert near > 0  # the seeds put some actuators into or near an obstacle


def test_obstacle_check_minimum_between_samples_is_found() -> None:
    """An actuator whose closest point to a box corner lies between two samples: the
    refinement reports the exact distance, not the sampled one."""
    box = Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.0)
    # a segment parallel to y, 0.1 m beyond the box's x = 0.5 face, spanning y in [-2, 2.3]
    a, b = np.array([0.6, -2.0, 0.0]), np.array([0.6, 2.3, 0.0])
    P = np.array([[a, b]])
    g, _ = obstacle_check(P, np.array([[0, 1]]), 0.02, (box,))
    assert g[0, 0] == pytest.approx(0.1 - 0.01, abs=1e-9)
    # not near (0.2 m over the top face, samples 5.1/32 m apart): the certified lower bound,
    # the smallest sample (0.2 m, on the face) minus half the sample spacing
    P2 = np.array([[[-3.0, 0.0, 0.7], [2.1, 0.0, 0.7]]])
    g2, _ = obstacle_check(P2, np.array([[0, 1]]), 0.0, (box,))
    assert g2[0, 0] == pytest.approx(0.2 - 0.5 * 5.1 / 32, abs=1e-12)
    # far away: the same bound, with the radius taken off
    P3 = np.array([[[5.0, -1.0, 0.0], [5.0, 1.0, 0.0]]])
    g3, _ = obstacle_check(P3, np.array([[0, 1]]), 0.1, (box,))
    assert g3[0, 0] == pytest.approx(4.5 - 0.5 * 2.0 / 32 - 0.05, abs=1e-12)


def test_obstacle_check_without_obstacles_or_actuators() -> None:
    P = np.zeros((2, 2, 3))
    g, mem = obstacle_check(P, np.array([[0, 1]]), 0.05, ())
    assert g.shape == (2, 0) and mem.shape == (0, 2)
    g, mem = obstacle_check(P, np.zeros((0, 2), dtype=np.int64), 0.05, (Box((0, 0, 0), (1, 1, 1)),))
    assert g.shape == (2, 0) and mem.shape == (0, 2)


def test_checker_finds_an_actuator_through_an_obstacle_where_it_is() -> None:
    scene = {
        "name": "t",
        "terrain": {"type": "flat"},
        "obstacles": [
            {"type": "box", "center": [5.0, 5.0, 0.5], "size": [0.2, 0.2, 1.0]},
            {"type": "cylinder", "center": [2.0, 0.0], "radius": 0.1, "height": 1.0},
        ],
    }
    obs = scene_from_spec(json.dumps(scene)).obstacles
    # actuators 0 (0-1) and 1 (2-3); frame 1 moves actuator 1 through the cylinder
    f0 = [[0, 0, 0.5], [1, 0, 0.5], [0, 1, 0.5], [1, 1, 0.5]]
    f1 = [[0, 0, 0.5], [1, 0, 0.5], [1.5, 0, 0.5], [2.5, 0, 0.5]]
    rep = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]], scene=scene, diameter=0.04), between=False)
    r = rep["obstacle"]
    exact = segment_obstacle_distance(np.array([1.5, 0, 0.5]), np.array([2.5, 0, 0.5]), obs[1]).distance[0]
    assert exact == 0.0
    assert not r.ok and r.frame == 1 and r.members == (1, 1) and r.worst == pytest.approx(-0.02, abs=1e-9)
    assert r.n_violations == 1
    assert r.where == "actuator 1 (2-3) and obstacle 1"
    assert not rep.ok
    # a scene without obstacles adds no obstacle class
    rep2 = check_trajectory(traj([f0, f0], [[0, 1], [2, 3]], scene={"name": "t"}), between=False)
    assert "obstacle" not in {c.name for c in rep2.results}


# --- the frame checks (check.py) ----------------------------------------------------------------


def _lattice(seed: int, T: int = 4, amp: float = 0.06):
    from larkit.robots import get_robot

    robot = get_robot("pyramid34")
    rng = np.random.default_rng(seed)
    P = robot.positions[None] + amp * rng.normal(size=(T, *robot.positions.shape))
    P[..., 2] += 0.02 - robot.positions[:, 2].min()  # some joints below z = 0
    return robot, P


def _brute_clearance(P: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Every disjoint pair's distance in every frame ``(T, pairs)``, by the constraint layer."""
    m = edges.shape[0]
    pairs = [(a, b) for a in range(m) for b in range(a + 1, m) if not set(edges[a]) & set(edges[b])]
    out = np.empty((P.shape[0], len(pairs)))
    for f in range(P.shape[0]):
        ea, eb = edges[[p[0] for p in pairs]], edges[[p[1] for p in pairs]]
        out[f] = segment_distance(P[f, ea[:, 0]], P[f, ea[:, 1]], P[f, eb[:, 0]], P[f, eb[:, 1]]).distance
    return out, pairs


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(("batch", "diam"), [(400_000, 0.6), (1, 0.6), (400_000, 0.01)])
def test_every_class_against_brute_force(seed: int, batch: int, diam: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """Worst value, its frame and members, and the number of violations of every frame
    class, against brute force over every frame and member (batches of one frame too)."""
    import larkit.check as check_mod

    monkeypatch.setattr(check_mod, "_BATCH", batch)
    robot, P = _lattice(seed)
    e = robot.edges
    lim = robot.limits
    atol = 1e-6  # diam 0.6 m: many pairs violate; 0.01 m: none, the closest pair is found
    rates = np.random.default_rng(seed).normal(size=(P.shape[0], e.shape[0]))
    tr = Trajectory(P, e, 0.1 * np.arange(len(P)), 1.0, 1.2, diam, length_rates=rates, rate_limit=1.0, min_angle=0.9)
    rep = check_trajectory(tr, atol, between=False)
    L = np.linalg.norm(P[:, e[:, 0]] - P[:, e[:, 1]], axis=2)
    d, pairs = _brute_clearance(P, e)
    cases = {
        "min_length": (L - 1.0, [(k,) for k in range(e.shape[0])]),
        "max_length": (1.2 - L, [(k,) for k in range(e.shape[0])]),
        "clearance": (d - diam, pairs),
        "ground": (P[..., 2], [(v,) for v in range(P.shape[1])]),
        "rate_limit": (1.0 - np.abs(rates), [(k,) for k in range(e.shape[0])]),
    }
    # angles: every pair of actuators at a joint, by arccos of the unit vectors
    ang, tri = [], []
    for v in range(P.shape[1]):
        inc = [k for k in range(e.shape[0]) if v in e[k]]
        for x, ka in enumerate(inc):
            for kb in inc[x + 1 :]:
                oa, ob = e[ka][e[ka] != v][0], e[kb][e[kb] != v][0]
                u, w = P[:, oa] - P[:, v], P[:, ob] - P[:, v]
                c = np.sum(u * w, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
                ang.append(np.arccos(np.clip(c, -1, 1)) - 0.9)
                tri.append((v, ka, kb))
    cases["angle"] = (np.stack(ang, axis=1), tri)
    assert {r.name for r in rep.results} == set(cases)
    for name, (g, members) in cases.items():
        r = rep[name]
        f, k = np.unravel_index(np.argmin(g), g.shape)
        assert r.worst == pytest.approx(g[f, k], abs=1e-9), name
        assert r.frame == f and r.members == tuple(members[k]), name
        assert r.n_violations == int(np.sum(g < -atol)), name
        assert r.ok == (g.min() >= -atol), name
        if name != "clearance" or diam > 0.1:
            assert r.n_violations > 0, name  # each class is violated somewhere: the counts are tested
    assert rep["angle"].unit == "rad" and rep["rate_limit"].unit == "m/s" and rep["clearance"].unit == "m"
    assert not rep.ok
    del lim


def test_thresholds_at_the_tolerance() -> None:
    """``g >= -atol`` is satisfied, ``g < -atol`` is not; at exactly zero tolerance too."""
    f = [[0, 0, 0.2], [1.0, 0, 0.2]]
    for atol, length, ok in [(1e-6, 1.0 + 5e-7, True), (1e-6, 1.0 + 2e-6, False), (0.0, 1.0, True)]:
        rep = check_trajectory(traj([f], [[0, 1]], max_length=1.0, min_length=0.1), atol)
        assert rep["max_length"].ok, (atol, length)
        g = [[0, 0, 0.2], [length, 0, 0.2]]
        r = check_trajectory(traj([g], [[0, 1]], max_length=1.0), atol)["max_length"]
        assert r.ok == ok and r.n_violations == (0 if ok else 1)
        assert r.worst == pytest.approx(1.0 - length, abs=1e-15)


@pytest.mark.parametrize("atol", [-1e-9, math.nan, math.inf])
def test_a_bad_tolerance_is_an_input_error(atol: float) -> None:
    with pytest.raises(InputError, match="atol: must be a finite number >= 0"):
        check_trajectory(traj([[[0, 0, 0], [1, 0, 0]]], [[0, 1]]), atol)


def test_ground_on_recorded_terrain_and_switched_off() -> None:
    # a slope rising 0.2 m per metre along +x: 0.2 m high at x = 1
    slope = {"type": "slope", "gradient": [0.2, 0.0], "z0": 0.0}
    f = [[0.0, 0, 0.05], [1.0, 0, 0.05]]
    rep = check_trajectory(traj([f, f], [[0, 1]], terrain=slope))
    h = 0.2
    r = rep["ground"]
    assert r.worst == pytest.approx(0.05 - h, abs=1e-12) and r.members == (1,) and r.where == "vertex 1"
    assert r.n_violations == 2 and not rep.ok
    off = traj([f, f], [[0, 1]], terrain=slope, extra={"ground": np.array([False])})
    rep_off = check_trajectory(off)
    names = {c.name for c in rep_off.results}
    assert "ground" not in names and "ground_between" not in names
    assert "ground not checked: the run did not enforce it" in rep_off.notes
    on = traj([f, f], [[0, 1]], terrain=slope, extra={"ground": np.array([True])})
    assert check_trajectory(on)["ground"].worst == pytest.approx(0.05 - h, abs=1e-12)


def test_report_fields_table_and_dict() -> None:
    f0 = [[0, 0, 0.2], [1.0, 0, 0.2], [0, 1, 0.2], [1, 1, 0.2]]
    f1 = [[0, 0, 0.2], [1.0, 0, 0.2], [0, 1, -0.1], [1, 1, 0.2]]
    tr = traj([f0, f1], [[0, 1], [2, 3]], complete=False)
    rep = check_trajectory(tr)
    assert isinstance(rep, CheckReport) and rep.n_frames == 2 and rep.atol == 1e-6 and not rep.complete
    with pytest.raises(KeyError, match="no such class"):
        rep["no such class"]
    d = rep.to_dict()
    assert d["ok"] is False and d["n_frames"] == 2 and d["atol"] == 1e-6 and d["complete"] is False
    assert d["notes"] == rep.notes and d["source"] == ""
    by = {c["name"]: c for c in d["constraints"]}
    assert [c["name"] for c in d["constraints"]] == [r.name for r in rep.results]
    g = by["ground"]
    assert g == {
        "name": "ground",
        "ok": False,
        "worst": pytest.approx(-0.1),
        "unit": "m",
        "frame": 1,
        "members": [2],
        "where": "vertex 2",
        "n_violations": 1,
    }
    assert by["clearance"]["where"] == "actuators 0 (0-1) and 1 (2-3)"
    assert by["min_length"]["where"] == "actuator 0 (0-1)" or by["min_length"]["where"] == "actuator 1 (2-3)"
    text = rep.format_table()
    lines = text.splitlines()
    assert lines[0] == "trajectory: 2 frames (incomplete run)"
    assert lines[1].split() == ["constraint", "worst", "g", "frame", "status", "where"]
    ground_line = next(ln for ln in lines if ln.split()[0] == "ground")
    assert "VIOLATED (1)" in ground_line and "vertex 2" in ground_line and "-0.1 m" in ground_line
    ok_line = next(ln for ln in lines if ln.split()[0] == "max_length")
    assert " ok " in ok_line
    assert lines[-1] == "  INFEASIBLE (tolerance 1e-06)"
    good = check_trajectory(traj([f0, f0], [[0, 1], [2, 3]]))
    assert good.ok and good.format_table().splitlines()[-1] == "  feasible (tolerance 1e-06)"
    assert good.format_table().splitlines()[0] == "trajectory: 2 frames"
    # a class with nothing to check: worst inf, written as null
    single = check_trajectory(traj([f0[:2]], [[0, 1]]))
    c = single["clearance"]
    assert c.ok and c.worst == math.inf and c.n_violations == 0 and c.members == ()
    assert c.where == "no pair of actuators without a shared joint"
    assert {x["name"]: x for x in single.to_dict()["constraints"]}["clearance"]["worst"] is None


def test_report_notes_are_in_the_table_and_the_module_is_callable() -> None:
    import larkit
    import larkit.check as check_mod

    f = [[0.0, 0, 0.05], [1.0, 0, 0.05]]
    off = traj([f], [[0, 1]], extra={"ground": np.array([False])})
    rep = check_mod(off, 0.5)
    assert isinstance(rep, CheckReport) and rep.atol == 0.5
    assert "  note: ground not checked: the run did not enforce it" in rep.format_table().splitlines()
    assert larkit.check(off).atol == 1e-6


def test_class_result_defaults() -> None:
    r = ClassResult("x", 1.0, 0, (), "", True, 0)
    assert r.unit == "m"


def test_point_segment_distance_hand_cases() -> None:
    a = np.array([[0.0, 0, 0]] * 4)
    b = np.array([[2.0, 0, 0]] * 3 + [[0.0, 0, 0]])  # the last segment is a point
    x = np.array([[1.0, 1, 0], [-1.0, 0, 0], [3.0, 0, 4], [0.0, 3, 4]])
    np.testing.assert_allclose(point_segment_distance(x, a, b), [1.0, 1.0, math.sqrt(17), 5.0], atol=1e-15)


def test_segment_pair_distance_interior_and_degenerate_cases() -> None:
    # crossing skew lines 0.3 apart, closest points interior to both
    p, q = np.array([[-1.0, 0, 0]]), np.array([[1.0, 0, 0]])
    r, w = np.array([[0.2, -1, 0.3]]), np.array([[0.2, 1, 0.3]])
    assert segment_pair_distance(p, q, r, w)[0] == pytest.approx(0.3, abs=1e-15)
    # nearly parallel (det tiny relative to a c): the endpoint distances decide
    r2, w2 = np.array([[-1.0, 0.5, 0]]), np.array([[1.0, 0.5 + 1e-9, 0]])
    assert segment_pair_distance(p, q, r2, w2)[0] == pytest.approx(0.5, abs=1e-8)
    # closest points at an end of one segment (s = 1 exactly): the endpoint distance
    r3, w3 = np.array([[1.0, -1, 0.4]]), np.array([[1.0, 1, 0.4]])
    assert segment_pair_distance(p, q, r3, w3)[0] == pytest.approx(0.4, abs=1e-15)
    rng = np.random.default_rng(11)
    P = rng.normal(size=(4, 500, 3))
    ref = segment_distance(*P).distance
    np.testing.assert_allclose(segment_pair_distance(*P), ref, atol=1e-12)


# --- the large robots' pair search (check_common._near_pairs) -------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_near_pairs_keeps_every_close_pair_and_only_nearly_close_ones(seed: int) -> None:
    """Every disjoint pair closer than ``radius`` is returned (brute force over all pairs,
    by the constraint layer's segment distance); every returned pair is within ``radius +
    h`` (h = half the median length, the sample spacing); pairs are disjoint, a < b, unique."""
    from larkit.check_common import _near_pairs

    rng = np.random.default_rng(seed)
    n, m = 30, 60
    pos = rng.random((n, 3)) * 3.0
    edges = np.unique(np.sort(rng.integers(0, n, size=(3 * m, 2)), axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]][:m]
    L = np.linalg.norm(pos[edges[:, 1]] - pos[edges[:, 0]], axis=1)
    h = float(np.median(L)) / 2
    for radius in (0.05, 0.3):
        got = _near_pairs(pos, edges, radius)
        assert got.ndim == 2 and got.shape[1] == 2
        keys = got[:, 0] * m + got[:, 1]
        assert np.all(got[:, 0] < got[:, 1]) and np.all(np.diff(keys) > 0)  # a < b, sorted, unique
        assert not any(set(edges[a]) & set(edges[b]) for a, b in got.tolist())
        a, b = np.triu_indices(m, 1)
        disjoint = np.array([not set(edges[i]) & set(edges[j]) for i, j in zip(a, b, strict=True)])
        a, b = a[disjoint], b[disjoint]
        d = segment_distance(pos[edges[a, 0]], pos[edges[a, 1]], pos[edges[b, 0]], pos[edges[b, 1]]).distance
        must = set(zip(a[d < radius].tolist(), b[d < radius].tolist(), strict=True))
        may = set(zip(a[d <= radius + h].tolist(), b[d <= radius + h].tolist(), strict=True))
        got_set = set(map(tuple, got.tolist()))
        assert must <= got_set <= may
        assert len(must) > 0 and len(may) > len(must)  # the seeds exercise both bounds


def test_near_pairs_with_a_zero_length_actuator() -> None:
    """A point-like actuator (length 0) is sampled once and still found."""
    from larkit.check_common import _near_pairs

    pos = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0.01, 0], [0.5, 0.01, 0], [3, 3, 3], [4, 3, 3]], dtype=float)
    edges = np.array([[0, 1], [2, 3], [4, 5]])
    got = _near_pairs(pos, edges, 0.02)
    assert got.tolist() == [[0, 1]]


# --- between frames (check_between.py) -----------------------------------------------------------

OCTA_E = np.array([[0, 1], [0, 2], [0, 3], [0, 4], [5, 1], [5, 2], [5, 3], [5, 4], [1, 2], [2, 3], [3, 4], [4, 1]])
OCTA = np.array([[0, 0, 1.0], [1, 0, 0.5], [0, 1, 0.5], [-1, 0, 0.5], [0, -1, 0.5], [0, 0, 0.0]])


def _dense(P: np.ndarray, S: int = 2001) -> np.ndarray:
    """Frames sampled densely along each straight step: ``(T-1, S, n, 3)``."""
    s = np.linspace(0.0, 1.0, S)[None, :, None, None]
    return P[:-1, None] + s * (P[1:] - P[:-1])[:, None]


def _check_rows(r: ClassResult, g: np.ndarray, members: list, atol: float, slack: float) -> None:
    """``g`` ``(T-1, S, k)`` densely sampled values: worst within ``slack`` below the dense
    minimum and at most ``atol`` above it; frame and members of the worst row; the count of
    rows (transition, member) violated."""
    per_row = g.min(axis=1)  # (T-1, k)
    f, k = np.unravel_index(np.argmin(per_row), per_row.shape)
    assert per_row[f, k] - slack <= r.worst <= per_row[f, k] + atol, r
    assert r.frame == f and r.members == tuple(members[k]), r
    assert r.n_violations == int(np.sum(per_row < -atol)), r
    assert r.ok == (r.worst >= -atol)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("large", [False, True])
def test_between_frames_against_dense_sampling(seed: int, large: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """A random octahedron motion over a stepped floor: every class between frames against
    dense sampling of the straight steps (2001 points a step), with frame, members and
    violation counts; ``large`` takes the large-robot pair search."""
    import larkit.check_common as common

    if large:
        monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 5)
    rng = np.random.default_rng(seed)
    T = 4
    P = OCTA[None] + 0.35 * rng.normal(size=(T, 6, 3))
    P[..., 2] += 0.05
    step = {"type": "step", "height": 0.08, "position": 0.1, "ramp": 0.3}
    from larkit.terrain import terrain_from_spec

    ter = terrain_from_spec(json.dumps(step))
    diam, atol, min_len, min_angle = 0.25, 1e-6, 0.9, 0.5
    tr = traj(P, OCTA_E, terrain=step, diameter=diam, min_length=min_len, max_length=9.0, min_angle=min_angle)
    tr = Trajectory(**{**tr.__dict__, "rate_limit": 4.0})
    rep = check_trajectory(tr, atol)
    Q = _dense(P)  # (T-1, S, n, 3)
    e = OCTA_E
    d = Q[:, :, e[:, 0]] - Q[:, :, e[:, 1]]
    L = np.linalg.norm(d, axis=3)
    _check_rows(rep["min_length_between"], L - min_len, [(k,) for k in range(len(e))], atol, 1e-9)
    # clearance: every disjoint pair, by the constraint layer's segment distance
    pairs = [(a, b) for a in range(len(e)) for b in range(a + 1, len(e)) if not set(e[a]) & set(e[b])]
    X = Q.reshape(-1, 6, 3)
    dist = np.stack(
        [segment_distance(X[:, e[a, 0]], X[:, e[a, 1]], X[:, e[b, 0]], X[:, e[b, 1]]).distance for a, b in pairs],
        axis=1,
    ).reshape(T - 1, -1, len(pairs))
    _check_rows(rep["clearance_between"], dist - diam, pairs, atol, 2e-3)
    # ground over the step's ramp
    hz = np.asarray(ter.height(Q[..., :2].reshape(-1, 2))).reshape(Q.shape[:3])
    _check_rows(rep["ground_between"], Q[..., 2] - hz, [(v,) for v in range(6)], atol, 2e-3)
    # joint angles by arccos
    tri = [(v, ka, kb) for v in range(6) for ka in range(12) for kb in range(ka + 1, 12) if v in e[ka] and v in e[kb]]
    angs = []
    for v, ka, kb in tri:
        oa, ob = e[ka][e[ka] != v][0], e[kb][e[kb] != v][0]
        u, w = Q[:, :, oa] - Q[:, :, v], Q[:, :, ob] - Q[:, :, v]
        c = np.sum(u * w, axis=2) / np.linalg.norm(u, axis=2) / np.linalg.norm(w, axis=2)
        angs.append(np.arccos(np.clip(c, -1, 1)) - min_angle)
    _check_rows(rep["angle_between"], np.stack(angs, axis=2), tri, atol, 5e-3)
    # rates from finite differences of the lengths along each step (dt = 0.1 s)
    rate = np.abs(np.diff(L, axis=1)) / (1 / 2000) / 0.1
    r = rep["rate_from_positions"]
    per = 4.0 - rate.max(axis=1)
    f, k = np.unravel_index(np.argmin(per), per.shape)
    assert r.worst == pytest.approx(per[f, k], abs=2e-2) and (r.frame, r.members) == (f, (k,))
    assert r.n_violations == int(np.sum(per < 0))
    # the seeds violate every class somewhere
    for name in ("min_length_between", "clearance_between", "angle_between", "rate_from_positions"):
        assert rep[name].n_violations > 0, name
    assert rep["ground_between"].worst < 0.05


def test_near_miss_between_frames_is_certified_clear() -> None:
    """An actuator passing 0.1 m over another (diameter 0.05): certified clear, with the
    exact closest distance at s = 0.5 once the bound comes near."""
    A = [[0, 0, 1], [1, 0, 1]]
    f0 = [*A, [-0.5, 0.5, 1.1], [-0.5, -0.5, 1.1]]
    f1 = [*A, [1.5, 0.5, 1.1], [1.5, -0.5, 1.1]]
    r = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]]))["clearance_between"]
    assert r.ok and r.n_violations == 0
    assert r.worst == pytest.approx(0.1 - 0.05, abs=1e-6) and r.members == (0, 1) and r.frame == 0
    # far apart (4 m above): the documented lower bound from the midpoints c and half
    # lengths h, lb = (|c_a - c_b| - h_a - h_b at both ends - lip) / 2 - diameter, with lip
    # the largest end motion relative to the mean (0.5 m) of each actuator: 0.5 + 0.5
    f2 = [*A, [-0.5, 0.5, 5.0], [-0.5, -0.5, 5.0]]
    f3 = [*A, [0.5, 0.5, 5.0], [0.5, -0.5, 5.0]]
    far = check_trajectory(traj([f2, f3], [[0, 1], [2, 3]]))["clearance_between"]
    lb = 0.5 * ((math.sqrt(17.0) - 1.0) + (4.0 - 1.0) - 1.0) - 0.05
    assert far.ok and far.worst == pytest.approx(lb, abs=1e-12) and far.members == (0, 1) and far.frame == 0
    assert far.worst < 4.0 - 0.05  # below the exact distance
    assert "a lower bound; no pair comes close" in far.where


def _empty(r: ClassResult, name: str, unit: str = "m") -> None:
    assert (r.name, r.worst, r.ok, r.n_violations, r.members, r.frame, r.unit) == (name, math.inf, True, 0, (), 0, unit)


def test_classes_with_nothing_to_check_between_frames() -> None:
    """Each class between frames is reported, named and empty (worst inf, ok) when it has
    no transition of its kind: only rolls, no pair of actuators, no joint angle."""
    # one actuator, two straight steps: no pair, no angle, flat ground (the frames decide)
    f = [[0, 0, 0.2], [1, 0, 0.2]]
    rep = check_trajectory(traj([f, f, f], [[0, 1]], min_angle=0.3, rate_limit=1.0, format_version=2))
    _empty(rep["clearance_between"], "clearance_between")
    _empty(rep["angle_between"], "angle_between", "rad")
    _empty(rep["ground_between"], "ground_between")
    assert rep["ground_between"].where == "no transition of this kind"
    for name in ("roll_lengths", "roll_rigid", "roll_lands"):  # format 2 without a roll
        _empty(rep[name], name)
    assert rep["rate_from_positions"].worst == 1.0 and rep["rate_from_positions"].unit == "m/s"
    # a trajectory of rolls only (format 2): no straight step
    TET = np.array([[0, 0, 0.0], [1, 0, 0], [0.5, 0.8, 0], [0.5, 0.3, 0.8]])
    TET[2, 2] = 0.3
    c, s = math.cos(-0.3), math.sin(-0.3)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    rolled = TET @ R.T
    E = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    t = traj([TET, rolled], E, rolled=np.array([False, True]), min_angle=0.2, rate_limit=1.0, max_length=3.0)
    rep2 = check_trajectory(t)
    for name in ("min_length_between", "clearance_between"):
        _empty(rep2[name], name)
    _empty(rep2["angle_between"], "angle_between", "rad")
    _empty(rep2["rate_from_positions"], "rate_from_positions", "m/s")
    assert rep2["roll_lengths"].ok and rep2["roll_rigid"].ok and rep2["roll_rigid"].frame == 0
    assert rep2["ground_between"].worst == pytest.approx(0.0, abs=1e-9)  # joints 0, 1 on the pivot line


def _angle_dip(L: float, s_star: float, depth: float, min_angle: float = 0.3):
    """Joint 0 with actuators to joint 1 (fixed, along +x, length L) and to joint 2, which
    moves on a straight line at height ``depth`` over the x axis: the angle is smallest
    (``atan(depth / L)``) at ``s = s_star``; both ends open wide."""
    base = [[0, 0, 1.0], [L, 0, 1.0]]
    # joint 2 runs from (L, -a, 1 + depth) to (L, b, 1 + depth), passing y = 0 at s_star
    a, b = 2.0 * L * s_star, 2.0 * L * (1 - s_star)
    f0, f1 = [*base, [L, -a, 1.0 + depth]], [*base, [L, b, 1.0 + depth]]
    return traj([f0, f1], [[0, 1], [0, 2]], min_angle=min_angle, max_length=50.0, min_length=0.01)


@pytest.mark.parametrize("L", [0.2, 5.0])
@pytest.mark.parametrize("s_star", [1 / 3, 0.6180339887])
def test_an_angle_closing_between_dyadic_samples(L: float, s_star: float) -> None:
    """The angle's minimum sits at a non-dyadic ``s`` between samples, for short and long
    actuators (the rate bound divides by the length): found and valued exactly when it
    violates, certified when it does not (by hand: ``atan(depth / L)``)."""
    for depth, violated in ((0.1 * L * math.tan(0.3), True), (L * math.tan(0.3 + 2e-3), False)):
        rep = check_trajectory(_angle_dip(L, s_star, depth))
        assert rep["angle"].ok  # both frames open wide
        r = rep["angle_between"]
        exact = math.atan(depth / L) - 0.3
        assert r.ok == (not violated), (depth, r)
        if violated:
            assert r.worst == pytest.approx(exact, abs=1e-6) and r.members == (0, 0, 1)
            assert r.where == (
                f"vertex 0 between actuator 0 (0-1) and actuator 1 (0-2) at s={s_star:.3f}, between frames 0 and 1"
            )
        else:
            assert exact - 1e-6 <= r.worst <= exact + 1e-6 or r.worst >= -1e-6


def test_degenerate_motions_are_checked_without_warnings() -> None:
    """An actuator shrinking through zero length, a joint angle between a zero-length
    actuator and another, a zero-duration step: the checker reports them as violations
    (one-line results, no numpy RuntimeWarning on stderr)."""
    import warnings

    f0 = [[0, 0, 0.5], [1, 0, 0.5], [0, 0, 0.5], [2, 0, 0.5]]
    f1 = [[0, 0, 0.5], [-1, 0, 0.5], [0, 0, 0.5], [2, 1, 0.5]]  # 0-1 passes through length 0
    t = traj([f0, f1, f1], [[0, 1], [0, 2], [0, 3]], min_angle=0.2, rate_limit=1.0, dt=0.0, min_length=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = check_trajectory(t)
    assert rep["min_length_between"].worst == pytest.approx(0.0, abs=1e-12)
    assert not rep["angle"].ok  # actuator 1 (0-2) has zero length: its angles are 0
    assert rep["angle_between"].worst == pytest.approx(-0.2)  # the angle 0 of a zero-length actuator, sampled
    assert rep["rate_from_positions"].worst == -math.inf  # motion in zero time


def test_an_infinite_rate_bound_is_undecided_not_bisected() -> None:
    """``lip = inf`` rows: -inf (reported as the violation they may be) unless a sample
    already violates; finite rows beside them are unaffected. Counted evaluations: an
    infinite row is evaluated at its two ends only."""
    from larkit.check_between import lipschitz_minimum

    calls = []

    def g(r: np.ndarray, s: np.ndarray) -> np.ndarray:
        calls.append(r.size)
        base = np.array([0.5, -0.5, 0.5])[r]
        return base + 0.1 * np.sin(7 * s)

    value, _ = lipschitz_minimum(g, np.array([np.inf, np.inf, 0.7]), 1e-6)
    # row 2: 0.5 + 0.1 sin(7 s) (minimum 0.4) is certified at once, (0.5 + 0.566 - 0.7) / 2 >= 0:
    # its value is the smallest sample, 0.5 at s = 0, an upper bound of a certified minimum
    assert value[0] == -math.inf and value[1] == pytest.approx(-0.5) and value[2] == 0.5
    assert sum(calls) < 200


@pytest.mark.parametrize("seed", range(6))
def test_kabsch_recovers_a_rotation_and_flags_a_reflection(seed: int) -> None:
    """A random rotation (QR of a Gaussian matrix, sign-fixed to det +1) and translation
    are recovered to round-off; a mirrored copy gives det < 0 and still a proper rotation."""
    from larkit.check_between import _kabsch

    rng = np.random.default_rng(seed)
    Q, Rr = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(Rr))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    t = rng.normal(size=3)
    A = rng.normal(size=(7, 3)) + 3.0  # away from the origin: centring matters
    B = A @ Q.T + t
    R, tt, det = _kabsch(A, B)
    np.testing.assert_allclose(R, Q, atol=1e-12)
    np.testing.assert_allclose(tt, t, atol=1e-12)
    assert det > 0 and np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    M = B * np.array([1.0, 1.0, -1.0])  # a reflection of B
    R2, _, det2 = _kabsch(A, M)
    assert det2 < 0 and np.linalg.det(R2) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(R2 @ R2.T, np.eye(3), atol=1e-12)


def test_obstacle_refinement_near_an_end_and_lower_bounds_beside_it() -> None:
    """Closest points just inside the first and the last sample interval are refined to
    the exact distance (a vertical cylinder of radius 0.5 on the z axis, an actuator along
    y at x = 1 whose closest point y = 0 is 0.01 m from one end: exact 0.5 m); in the same
    call a far actuator keeps the documented lower bound (smallest sample minus half the
    spacing) and one just outside the refinement window (by 0.5 mm) is refined too."""
    cyl = Cylinder((0.0, 0.0), 0.5, 0.0, 1.0)
    r = 0.45
    P = np.array(
        [
            [
                [1.0, -0.01, 0.5],  # 0-1: closest point in the first interval
                [1.0, 3.19, 0.5],
                [1.0, -3.19, 0.5],  # 2-3: closest point in the last interval
                [1.0, 0.01, 0.5],
                [9.0, -1.6, 0.5],  # 4-5: far away, along y at x = 9 (samples hit y = 0)
                [9.0, 1.6, 0.5],
            ]
        ]
    )
    edges = np.array([[0, 1], [2, 3], [4, 5]])
    g, _ = obstacle_check(P, edges, 2 * r, (cyl,))
    assert g[0, 0] == pytest.approx(0.5 - r, abs=1e-9)
    assert g[0, 1] == pytest.approx(0.5 - r, abs=1e-9)
    assert g[0, 2] == pytest.approx(9.0 - 0.5 - 0.5 * 3.2 / 32 - r, abs=1e-12)
    # the refinement window: lower - r < half_gap + 1 mm. Here the smallest sample is the
    # exact 0.5 (y = 0 is a sample), half_gap = 0.05: the window ends at r = 0.5 - 0.101.
    Q = np.array([[[1.0, -1.6, 0.5], [1.0, 1.6, 0.5]]])
    inside = obstacle_check(Q, np.array([[0, 1]]), 2 * (0.5 - 0.1005), (cyl,))[0][0, 0]
    assert inside == pytest.approx(0.1005, abs=1e-9)  # refined: the exact distance
    outside = obstacle_check(Q, np.array([[0, 1]]), 2 * (0.5 - 0.1015), (cyl,))[0][0, 0]
    assert outside == pytest.approx(0.1015 - 0.05, abs=1e-12)  # a lower bound


def test_obstacle_refinement_is_exact_at_a_sharp_corner() -> None:
    """An actuator passing 1 mm outside a box's vertical edge, across the diagonal: the
    distance ``sqrt(1e-6 + s^2)`` is sharply curved at its minimum (1 mm, by hand), so
    only a tight refinement (``xatol`` 1e-12) gets it to 1e-12 m; a loose one is ~1e-9 off."""
    box = Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.0)
    d, L, u0 = 1e-3, 2.0, 0.301
    c = np.array([0.5 + d / math.sqrt(2), 0.5 + d / math.sqrt(2), 0.0])
    v = np.array([1.0, -1.0, 0.0]) / math.sqrt(2)
    P = np.array([[c - u0 * L * v, c + (1 - u0) * L * v]])
    g, _ = obstacle_check(P, np.array([[0, 1]]), 0.0, (box,))
    assert g[0, 0] == pytest.approx(d, abs=1e-12)


def test_large_path_reach_is_each_steps_own_motion(monkeypatch: pytest.MonkeyPatch) -> None:
    """The large robots' between-frames pair search reaches as far as the step's own
    motion: actuators crossing on the way out (frame 0 -> 1) and back (1 -> 2) are found
    in both steps, also where the frame before (wrapping to the last one for step 0) is
    the same as the start."""
    import larkit.check_common as common

    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    A = [[0, 0, 1], [1, 0, 1]]
    f0 = [*A, [0.5, -0.5, 0.8], [0.5, 0.5, 0.8]]
    f1 = [*A, [0.5, -0.5, 1.2], [0.5, 0.5, 1.2]]
    r = check_trajectory(traj([f0, f1, f0], [[0, 1], [2, 3]]))["clearance_between"]
    assert not r.ok and r.n_violations == 2 and r.frame == 0 and r.members == (0, 1)
    assert r.worst == pytest.approx(-0.05, abs=1e-6)


def test_large_path_reach_is_each_joints_motion_not_its_position(monkeypatch: pytest.MonkeyPatch) -> None:
    """Actuator 2-3 turns through the origin (each end goes to minus itself, so the sum of
    the two positions is 0) and sweeps through actuator 0-1, 1 m away at the start: the
    pair must be searched within twice the joints' motion (4.5 m), not anything smaller."""
    import larkit.check_common as common

    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    A = [[-0.1, 0, 0], [0.1, 0, 0]]
    f0 = [*A, [0, -0.5, -1.0], [0, 0.5, -1.0]]
    f1 = [*A, [0, 0.5, 1.0], [0, -0.5, 1.0]]
    r = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]], min_length=0.05))["clearance_between"]
    assert not r.ok and r.members == (0, 1) and r.frame == 0
    assert r.worst == pytest.approx(-0.05, abs=1e-6)  # they meet at the origin half way


def test_large_path_with_no_pair_within_reach(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two actuators 3 m apart moving 0.1 m: the large path finds no pair within reach
    and reports the class, empty (worst inf, ok, nothing counted)."""
    import larkit.check_common as common

    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    f0 = [[0, 0, 1], [1, 0, 1], [0, 3, 1], [1, 3, 1]]
    f1 = [[0, 0, 1.1], [1, 0, 1.1], [0, 3, 1], [1, 3, 1]]
    r = check_trajectory(traj([f0, f1, f0], [[0, 1], [2, 3]]))["clearance_between"]
    _empty(r, "clearance_between")
    assert r.where == "no transition of this kind"


def test_near_pairs_samples_the_middle_of_long_actuators() -> None:
    """Two 1 m actuators crossing at their middles 1 cm apart (every end 0.7 m from the
    other actuator's ends): the samples must be at most the spacing apart along each
    actuator, so the crossing is found."""
    from larkit.check_common import _near_pairs

    pos = np.array([[-0.5, 0, 0], [0.5, 0, 0], [0, -0.5, 0.01], [0, 0.5, 0.01]], dtype=float)
    assert _near_pairs(pos, np.array([[0, 1], [2, 3]]), 0.02).tolist() == [[0, 1]]
