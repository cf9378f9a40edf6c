"""The default ``--min-sigma``: the sigma below which pyramid34's static forces exceed 10x its weight.

Samples configurations of pyramid34 standing on flat ground: every frame of the paper's S
with the formation cost and the guard off (``--min-sigma 0``, the run that passes near a
singularity, issue 21), plus seeded random perturbations of those frames (Gaussian, 2 cm
per coordinate, contacts kept on the ground). For each it computes, with its own numpy
SVD, sigma(H) (smallest singular value of ``H = [R; C]``) and sigma(R) (the (3n-6)-th
singular value of R), and with :func:`larkit.statics.solve_statics` (pinned contacts) the
largest |axial force|. It prints a table of the peak force against sigma and the sigma
below which the force exceeds ``FACTOR`` times the weight: the largest sigma of a sample
that does.

Needs :mod:`larkit.statics` (the statics branch). Run::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sigma_threshold.py [TRAJ.npz]
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from larkit.kinematics import rigidity_matrix
from larkit.robots import get_robot
from larkit.statics import solve_statics
from larkit.trajectory import load_trajectory

FACTOR = 10.0
SEED = 21
PERTURB_M = 0.02
N_PERTURB = 2


def sigmas(positions: np.ndarray, edges: np.ndarray, contacts: np.ndarray) -> tuple[float, float]:
    """(sigma(H), sigma(R)) by dense numpy SVD, own code."""
    n = positions.shape[0]
    R = rigidity_matrix(positions, edges).toarray()
    C = np.zeros((3 * len(contacts), 3 * n))
    for r, v in enumerate(contacts):
        C[3 * r : 3 * r + 3, 3 * v : 3 * v + 3] = np.eye(3)
    sH = np.linalg.svd(np.vstack([R, C]), compute_uv=False)
    sR = np.linalg.svd(R, compute_uv=False)
    return float(sH[3 * n - 1]), float(sR[3 * n - 7])


def main() -> None:
    robot = get_robot("pyramid34")
    if len(sys.argv) > 1:
        traj_path = Path(sys.argv[1])
    else:
        tmp = Path(tempfile.mkdtemp())
        args = ["locomote", "pyramid34", "--cost", "formation", "--min-sigma", "0", "--out", str(tmp / "run")]
        subprocess.run([sys.executable, "-m", "larkit", *args, "--quiet"], check=False)
        traj_path = tmp / "run" / "trajectory.npz"
    traj = load_trajectory(traj_path)
    rng = np.random.default_rng(SEED)
    rows = []
    weight = None
    for k in range(traj.positions.shape[0]):
        base = traj.positions[k]
        contacts = np.flatnonzero(traj.contacts[k]) if traj.contacts is not None else np.flatnonzero(base[:, 2] < 1e-3)
        samples = [base]
        for _ in range(N_PERTURB):
            p = base + PERTURB_M * rng.standard_normal(base.shape)
            p[contacts] = base[contacts]
            samples.append(p)
        for p in samples:
            sH, sR = sigmas(p, robot.edges, contacts)
            res = solve_statics(robot, p, contacts, on_flexible="nan", sigma=False)
            weight = res.weight
            f = float(np.nanmax(np.abs(res.axial_force))) if res.rigid else float("inf")
            rows.append((sH, sR, f))
    a = np.array(rows)
    assert weight is not None
    print(
        f"pyramid34: {a.shape[0]} configurations ({traj.positions.shape[0]} frames of the guard-off S "
        f"+ {N_PERTURB} perturbations of {PERTURB_M} m each), weight {weight:.1f} N"
    )
    print(f"{'sigma(H) bin':>18} {'n':>5} {'median |F| N':>14} {'max |F| N':>12} {'max |F|/W':>10}")
    edges_bins = [0, 1e-4, 1e-3, 3e-3, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 1.0]
    for lo, hi in itertools.pairwise(edges_bins):
        sel = (a[:, 0] >= lo) & (a[:, 0] < hi)
        if sel.any():
            f = a[sel, 2]
            print(f"{lo:8.0e}-{hi:<8.0e} {sel.sum():5d} {np.median(f):14.1f} {f.max():12.1f} {f.max() / weight:10.2f}")
    for col, name in ((0, "sigma(H)"), (1, "sigma(R)")):
        over = a[:, 2] > FACTOR * weight
        s_star = float(a[over, col].max()) if over.any() else 0.0
        print(
            f"{name}: largest sigma with |F| > {FACTOR:g} W = {s_star:.4g}  "
            f"(samples over: {int(over.sum())}; min sigma sampled {a[:, col].min():.3g})"
        )


if __name__ == "__main__":
    main()
