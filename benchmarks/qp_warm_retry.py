"""What the own QP solver's warm-start acceptance does on the paper's runs.

``SchurQP.solve`` takes a warm start's multipliers as its first iterate. When the answer
fails a check (dual feasibility, a violated row, an equality, complementarity) it now
solves again cold in the same call; before, it returned None and the caller fell back to
clarabel. This runs the two trajectory fixtures whose arrays the change moved (the paper's
cube morph, ``morph-cube-paper``, and the sparse-cost S, ``loco-sparse``; the guard off)
both ways, side by side, and prints for each how many warm starts there were, how many
failed a check, how many of those failed complementarity (the bug: a stale warm start
returned as optimal), and how far apart the two trajectories are::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/qp_warm_retry.py
"""

from __future__ import annotations

import numpy as np

import larkit
import larkit.qp.schur as schur

#: The runs of tests/fixtures/make_trajectory_fixtures.py whose arrays moved.
CASES = {
    "morph-cube-paper": lambda: larkit.morph("pyramid34", target="cube", iterations=25, points=300, min_sigma=0),
    "loco-sparse": lambda: larkit.locomote("pyramid34", cost="sparse", max_steps=60, min_sigma=0),
}


def run(case: str, retry_cold: bool) -> tuple[dict[str, int], larkit.Trajectory]:
    counts = {"warm starts": 0, "failed checks, retried cold": 0, "cold retry solved": 0, "failed complementarity": 0}
    solve, complementary = schur.SchurQP.solve, schur._complementary
    inside_warm = [False]

    def counted_complementary(*args: object, **kw: object) -> bool:
        ok = complementary(*args, **kw)  # type: ignore[arg-type]
        counts["failed complementarity"] += not ok
        return ok

    def counted_solve(self: schur.SchurQP, G: object, h: object, *args: object, warm: object = None, **kw: object):  # type: ignore[no-untyped-def]
        if warm:
            counts["warm starts"] += 1
            inside_warm[0] = True
            try:
                return solve(self, G, h, *args, warm=warm, **kw)
            finally:
                inside_warm[0] = False
        if inside_warm[0]:  # the cold retry of a failed warm start
            counts["failed checks, retried cold"] += 1
            if not retry_cold:
                return None  # the code before: the caller falls back to clarabel
            got = solve(self, G, h, *args, **kw)
            counts["cold retry solved"] += got is not None
            return got
        return solve(self, G, h, *args, **kw)

    schur.SchurQP.solve, schur._complementary = counted_solve, counted_complementary  # type: ignore[method-assign]
    try:
        traj = CASES[case]().trajectory
    finally:
        schur.SchurQP.solve, schur._complementary = solve, complementary  # type: ignore[method-assign]
    return counts, traj


def main() -> int:
    print("| run | warm starts | failed a check | of them, complementarity | cold retry solved "
          "| largest joint-position difference (m) | frames (now / before) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for case in CASES:
        (now, a), (before, b) = run(case, retry_cold=True), run(case, retry_cold=False)
        same = a.positions.shape == b.positions.shape
        diff = f"{float(np.max(np.abs(a.positions - b.positions))):.1e}" if same else "different frame counts"
        print(
            f"| {case} | {now['warm starts']} / {before['warm starts']} | {now['failed checks, retried cold']} "
            f"| {now['failed complementarity']} | {now['cold retry solved']} | {diff} | {len(a.time)} / {len(b.time)} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
