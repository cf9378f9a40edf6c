"""Figures (larkit.outputs.figures) and the trajectory helpers behind every output."""

from __future__ import annotations

import re

import numpy as np
import pytest
from PIL import Image
from scipy.optimize import minimize

from larkit.errors import InputError
from larkit.outputs import figures as plotting
from larkit.outputs._synthetic import synthetic_trajectory
from larkit.outputs.view import min_clearance_history, nonadjacent_pairs, segment_distances, view


def _brute_segment_distance(p1, q1, p2, q2):
    """Grid over (a, c) in [0, 1]^2, then a bounded local polish: independent of the closed form."""
    g = np.linspace(0, 1, 101)
    A, C = np.meshgrid(g, g, indexing="ij")
    pts1 = p1 + A[..., None] * (q1 - p1)
    pts2 = p2 + C[..., None] * (q2 - p2)
    d = np.linalg.norm(pts1 - pts2, axis=-1)
    i, j = np.unravel_index(np.argmin(d), d.shape)

    def f(v):
        return float(np.sum((p1 + v[0] * (q1 - p1) - p2 - v[1] * (q2 - p2)) ** 2))

    res = minimize(f, [g[i], g[j]], bounds=[(0, 1), (0, 1)], method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12})
    return min(np.sqrt(res.fun), d.min())


def test_segment_distance_matches_brute_force_on_random_segments():
    rng = np.random.default_rng(7)
    P1, Q1, P2, Q2 = (rng.normal(size=(120, 3)) for _ in range(4))
    Q2[:20] = P2[:20]  # points against segments
    Q1[20:40] = P1[20:40]
    Q1[40:50], Q2[40:50] = P1[40:50], P2[40:50]  # points against points
    Q2[50:70] = P2[50:70] + 0.7 * (Q1[50:70] - P1[50:70])  # parallel pairs
    fast = segment_distances(P1, Q1, P2, Q2)
    slow = np.array([_brute_segment_distance(*s) for s in zip(P1, Q1, P2, Q2, strict=True)])
    np.testing.assert_allclose(fast, slow, atol=1e-7)


@pytest.mark.parametrize(
    ("seg", "expected"),
    [
        # crossing at right angles, 0.5 apart in z
        (([-1, 0, 0], [1, 0, 0], [0, -1, 0.5], [0, 1, 0.5]), 0.5),
        # parallel, overlapping, 0.3 apart
        (([0, 0, 0], [1, 0, 0], [0.5, 0.3, 0], [2, 0.3, 0]), 0.3),
        # collinear with a gap of 1
        (([0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]), 1.0),
        # end point to end point
        (([0, 0, 0], [1, 0, 0], [2, 1, 0], [2, 2, 0]), np.sqrt(2.0)),
        # degenerate: a point against a segment
        (([0, 1, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 0]), 1.0),
        # both points
        (([0, 0, 0], [0, 0, 0], [3, 4, 0], [3, 4, 0]), 5.0),
        # T shape, touching
        (([0, 0, 0], [2, 0, 0], [1, 0, 0], [1, 1, 0]), 0.0),
    ],
)
def test_segment_distance_hand_cases(seg, expected):
    p1, q1, p2, q2 = (np.array(v, dtype=float) for v in seg)
    assert segment_distances(p1, q1, p2, q2) == pytest.approx(expected, abs=1e-12)
    assert segment_distances(p2, q2, p1, q1) == pytest.approx(expected, abs=1e-12)  # symmetric
    assert segment_distances(q1, p1, q2, p2) == pytest.approx(expected, abs=1e-12)  # orientation-free


def test_nonadjacent_pairs_of_octahedron():
    edges = synthetic_trajectory()["edges"]
    pairs = nonadjacent_pairs(edges)
    # every octahedron edge shares a vertex with 6 others (3 per end, excluding itself) -> 12*5/2 disjoint pairs
    brute = [(a, b) for a in range(12) for b in range(a + 1, 12) if not set(edges[a]) & set(edges[b])]
    assert [tuple(p) for p in pairs] == brute
    assert len(brute) == 12 * 5 // 2


def _brute_clearance(positions, edges):
    out = []
    for pos in positions:
        best = np.inf
        for a, b in nonadjacent_pairs(edges):
            best = min(
                best, _brute_segment_distance(pos[edges[a, 0]], pos[edges[a, 1]], pos[edges[b, 0]], pos[edges[b, 1]])
            )
        out.append(best)
    return np.array(out)


def test_min_clearance_agrees_with_brute_force():
    rng = np.random.default_rng(3)
    tr = synthetic_trajectory("morph", n_frames=3)
    tr["positions"] = tr["positions"] + rng.normal(scale=0.05, size=tr["positions"].shape)
    for key in ("lengths", "length_rates", "com"):
        del tr[key]
    tv = view(tr)
    brute = _brute_clearance(tv.positions, tv.edges)
    np.testing.assert_allclose(min_clearance_history(tv), brute, atol=1e-7)


@pytest.mark.parametrize("spread", [20.0, 2000.0])
def test_clearance_on_a_random_stick_cloud(spread):
    # Many short sticks scattered widely; at 2000 m no pair is within the broad phase's
    # first reach (1 m), so every pair is searched.
    rng = np.random.default_rng(11)
    n_sticks = 60
    p = rng.uniform(0, spread, size=(n_sticks, 3))
    q = p + rng.normal(scale=0.3, size=(n_sticks, 3))
    positions = np.concatenate([p, q])[None]
    edges = np.stack([np.arange(n_sticks), np.arange(n_sticks) + n_sticks], axis=1)
    tr = {"positions": positions, "edges": edges, "time": [0.0], "min_length": 0.0, "max_length": 2.0, "diameter": 1e-3}
    tv = view(tr)
    brute = min(segment_distances(p[a], q[a], p[b], q[b]) for a in range(n_sticks) for b in range(a + 1, n_sticks))
    assert (brute > 1.0) == (spread > 100)
    assert min_clearance_history(tv)[0] == pytest.approx(brute, abs=1e-12)


def test_recorded_min_clearance_is_preferred():
    tr = synthetic_trajectory(n_frames=6)
    tr["min_clearance"] = np.arange(6) * 0.01
    np.testing.assert_array_equal(min_clearance_history(view(tr)), tr["min_clearance"])


def test_view_derives_lengths_rates_and_com():
    tr = synthetic_trajectory(n_frames=8)
    full = view(tr)
    bare = {k: tr[k] for k in ("positions", "edges", "time", "min_length", "max_length", "diameter")}
    bare["masses"] = np.array([1.0, 2.0, 1.0, 1.0, 3.0, 1.0])
    tv = view(bare)
    np.testing.assert_allclose(tv.lengths, full.lengths, atol=1e-12)
    np.testing.assert_allclose(tv.length_rates, full.length_rates, atol=1e-12)
    assert np.all(tv.length_rates[-1] == 0)
    w = bare["masses"] / bare["masses"].sum()
    np.testing.assert_allclose(tv.com, np.einsum("tnk,n->tk", tr["positions"], w))
    assert tv.rate_limit is None


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"positions": None}, "'positions'"),
        ({"positions": np.zeros((3, 6, 2))}, "positions"),
        ({"edges": np.array([[0, 9]])}, "'edges': row 0 names a vertex outside 0..5: [0, 9]"),
        ({"time": np.linspace(1, 0, 40)}, "'time': decreases from frame 0 to 1"),
        ({"lengths": np.zeros((40, 5))}, "'lengths': expected shape"),
        ({"min_length": "abc"}, "min_length"),
        ({"com": np.full((40, 3), np.nan)}, "'com': non-finite value at index (0, 0)"),
    ],
)
def test_bad_trajectory_gives_input_error(change, needle):
    tr = synthetic_trajectory()
    tr.update(change)
    tr = {k: v for k, v in tr.items() if v is not None}
    with pytest.raises(InputError, match=re.escape(needle)):
        plotting.plot_constraint_history(tr, "/tmp/never-written.png")


@pytest.fixture(scope="module")
def loco():
    return synthetic_trajectory("locomotion", n_frames=30)


@pytest.fixture(scope="module")
def morph():
    return synthetic_trajectory("morph", n_frames=30)


def _is_png(path, min_side=200):
    with Image.open(path) as im:
        im.load()
        assert im.format == "PNG"
        assert min(im.size) >= min_side
        arr = np.asarray(im.convert("L"), dtype=float)
    assert arr.std() > 5  # something is drawn, not a blank page
    return im.size


def test_snapshots_png_grid(tmp_path, loco, morph):
    w6, h6 = _is_png(plotting.plot_snapshots(loco, tmp_path / "loco.png", n=6))
    w2, h2 = _is_png(plotting.plot_snapshots(morph, tmp_path / "morph.png", n=2, color=None))
    assert w6 > w2 and h6 > h2  # 3x2 grid against 2x1
    _is_png(plotting.plot_snapshots(loco, tmp_path / "rate.png", n=3, color="rate"))


def test_snapshots_fewer_frames_than_asked(tmp_path):
    tr = synthetic_trajectory(n_frames=2)
    _is_png(plotting.plot_snapshots(tr, tmp_path / "two.png", n=6))


@pytest.mark.parametrize("suffix", [".svg", ".pdf"])
def test_vector_formats_from_suffix(tmp_path, loco, suffix):
    out = plotting.plot_constraint_history(loco, tmp_path / f"fig5{suffix}")
    head = out.read_bytes()[:400]
    assert (b"<svg" in head) if suffix == ".svg" else head.startswith(b"%PDF")


def test_constraint_history_and_com_paths(tmp_path, loco):
    out = plotting.plot_constraint_history(loco, tmp_path / "sub" / "fig5.png")
    assert out == tmp_path / "sub" / "fig5.png"
    _is_png(out)
    other = dict(loco, com=loco["com"] + 0.05)
    _is_png(
        plotting.plot_com_paths(
            {"min rate (14)": loco, "formation (17)": other}, loco["waypoints"], tmp_path / "f4.png"
        )
    )
    _is_png(plotting.plot_com_paths({"one": loco}, None, tmp_path / "f4b.png"))


def test_constraint_history_text_in_svg(tmp_path, loco):
    svg = plotting.plot_constraint_history(loco, tmp_path / "f5.svg").read_text()
    for text in ("length (m)", "clearance (m)", "time (s)", "actuator diameter", "rate limit"):
        assert text in svg


def test_morph_history(tmp_path):
    it = np.arange(25)
    hist = {"iteration": it, "energy": 1 + np.exp(-it), "chamfer": np.exp(-it / 4), "hausdorff": 2 * np.exp(-it / 5)}
    _is_png(plotting.plot_morph_history(hist, tmp_path / "m.png"))
    svg = plotting.plot_morph_history(dict(hist, rounds=it % 3), tmp_path / "m.svg").read_text()
    for text in ("Chamfer", "Hausdorff", "iteration", "rounds"):
        assert text in svg
    with pytest.raises(InputError, match="equal lengths"):
        plotting.plot_morph_history({"energy": [1, 2], "chamfer": [1]}, tmp_path / "x.png")
    with pytest.raises(InputError, match="non-empty"):
        plotting.plot_morph_history({}, tmp_path / "x.png")


@pytest.mark.parametrize(
    "call",
    [
        lambda tr, p: plotting.plot_snapshots(tr, p),
        lambda tr, p: plotting.plot_constraint_history(tr, p),
        lambda tr, p: plotting.plot_com_paths({"a": tr}, None, p),
        lambda tr, p: plotting.plot_morph_history({"energy": [1.0]}, p),
    ],
)
def test_unknown_figure_suffix(tmp_path, loco, call):
    with pytest.raises(InputError, match=r"unknown figure suffix '\.jpg'"):
        call(loco, tmp_path / "fig.jpg")
    assert not (tmp_path / "fig.jpg").exists()


def test_bad_waypoints_and_runs(tmp_path, loco):
    with pytest.raises(InputError, match="waypoints"):
        plotting.plot_com_paths({"a": loco}, np.zeros((3, 3)), tmp_path / "f.png")
    with pytest.raises(InputError, match="non-empty mapping"):
        plotting.plot_com_paths({}, None, tmp_path / "f.png")
    with pytest.raises(InputError, match="--color"):
        plotting.plot_snapshots(loco, tmp_path / "f.png", color="speed")


def test_import_larkit_does_not_import_matplotlib():
    import subprocess
    import sys

    code = "import sys, larkit, larkit.outputs.figures, larkit.outputs; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_recorded_clearance_may_hold_nan_and_inf(tmp_path):
    tr = synthetic_trajectory(n_frames=6)
    tr["min_clearance"] = np.array([0.1, np.nan, 0.2, np.inf, 0.1, 0.1])
    _is_png(plotting.plot_constraint_history(tr, tmp_path / "f5.png"))


@pytest.mark.parametrize(
    "change",
    [
        {"edges": np.array([[0, 9]])},
        {"time": np.linspace(1, 0, 40)},
        {"lengths": np.zeros((40, 5))},
        {"com": np.full((40, 3), np.nan)},
        {"max_length": 0.0},
        {"masses": -np.ones(6)},
    ],
)
def test_one_validation_for_outputs_and_files(tmp_path, change):
    """The outputs' reader and the trajectory file share one validation: the same bad
    trajectory gives the same message through ``view`` and through ``save_trajectory``."""
    from larkit.trajectory import Trajectory, TrajectoryError, save_trajectory

    tr = synthetic_trajectory()
    tr.update(change)
    with pytest.raises(InputError) as via_view:
        view(tr)
    names = {f for f in Trajectory.__dataclass_fields__} - {"extra"}
    bad = Trajectory(**{k: v for k, v in tr.items() if k in names})
    with pytest.raises(TrajectoryError) as via_file:
        save_trajectory(bad, tmp_path / "t.npz")
    assert str(via_view.value) == str(via_file.value).replace(str(tmp_path / "t.npz"), "trajectory")
