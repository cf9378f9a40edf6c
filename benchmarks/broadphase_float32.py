"""Does the broad phase lose a candidate when given float32 positions without its float64
cast at entry (``candidate_pairs`` mutants 20 and 22, docs/testing.md)?

Builds pairs of actuators at just under the threshold apart, 1e4 m from the origin (float32
ulps ~1e-3 m), side by side and end to end, runs ``candidate_pairs`` with the cast removed
on their float32 coordinates, and counts pairs closer than the threshold that it drops::

    .venv/bin/python benchmarks/broadphase_float32.py
"""

from __future__ import annotations

import inspect

import numpy as np

import larkit.constraints.broadphase as bp
from larkit.constraints.segments import segment_distance

CAST = "positions = np.asarray(positions, dtype=np.float64)"


def uncast():  # type: ignore[no-untyped-def]
    src = inspect.getsource(bp.candidate_pairs)
    assert CAST in src, "candidate_pairs no longer has the cast this measures"
    ns = dict(vars(bp))
    exec(src.replace(CAST, "positions = np.asarray(positions)"), ns)
    return ns["candidate_pairs"]


def main(trials: int = 3000, threshold: float = 0.25) -> int:
    mutant = uncast()
    rng = np.random.default_rng(0)
    print("| layout | pairs closer than the threshold | dropped (method all) | dropped (method tree) |")
    print("|---|---|---|---|")
    for layout in ("side by side", "end to end"):
        close, dropped = 0, {"all": 0, "tree": 0}
        for _ in range(trials):
            a0 = np.float32(1e4) + rng.uniform(0, 1, size=3).astype(np.float32)
            a1 = a0 + np.array([rng.uniform(0.1, 2), 0, 0], np.float32)
            if layout == "side by side":
                off = np.array([rng.uniform(-0.5, 0.5), threshold * (1 - rng.uniform(0, 3e-7)), 0], np.float32)
                b0, b1 = a0 + off, a1 + off + rng.normal(scale=1e-3, size=3).astype(np.float32)
            else:
                b0 = a1 + np.array([threshold * (1 - rng.uniform(0, 1e-3)), 0, 0], np.float32)
                b1 = b0 + np.array([rng.uniform(0.1, 2), 0, 0], np.float32)
            p32 = np.array([a0, a1, b0, b1], dtype=np.float32)
            p64 = p32.astype(np.float64)
            if segment_distance(p64[[0]], p64[[1]], p64[[2]], p64[[3]]).distance[0] >= threshold:
                continue
            close += 1
            for method in dropped:
                dropped[method] += len(mutant(p32, np.array([[0, 1], [2, 3]]), threshold, method=method)) == 0
        print(f"| {layout} | {close} | {dropped['all']} | {dropped['tree']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
