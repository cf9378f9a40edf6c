"""The motion step's time in this tree against another larkit tree, side by side (issue 13.3).

Run: ``.venv/bin/python benchmarks/bench_step_versions.py --base-src DIR [--rounds 5]``
where ``DIR`` is the ``src`` of another checkout (e.g. ``git archive ba1182f src | tar -x``).
Each round runs one subprocess per tree, alternating, each timing the same 60-step walk of
pyramid34 (the task of ``bench_step.py``: feet held, ``v_cm = (0.2, 0, 0)``, eq. 14,
dt = 0.1 s) three times with the default options; prints the median CPU time per step of
each tree over the rounds and their ratio. Also checks that both trees produce the same
positions (bit for bit).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import hashlib, json, time, numpy as np, scipy.sparse as sp
from larkit.robots import get_robot
from larkit.kinematics import com_matrix, contact_matrix
from larkit.objectives import MinRate
from larkit.step import next_config
robot = get_robot("pyramid34")
pos0 = robot.positions
g = np.flatnonzero(pos0[:, 2] < 1e-9)
C = contact_matrix(robot.n_vertices, g, "xyz")
A = sp.vstack([C, com_matrix(robot.masses)], format="csr")
b = np.concatenate([np.zeros(C.shape[0]), [0.2, 0.0, 0.0]])
best, ok = [], 0
for _ in range(3):
    pos = pos0
    t0 = time.process_time()
    for _ in range(60):
        r = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
        if not r.ok:
            break
        ok += 1
        pos = r.positions
    best.append((time.process_time() - t0) / 60)
print(json.dumps({"per_step": min(best), "ok": ok, "digest": hashlib.sha256(pos.tobytes()).hexdigest()}))
"""


def run(src: str) -> dict:
    env = dict(os.environ, PYTHONPATH=src, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base-src", required=True, help="src directory of the other larkit tree")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    here = str(Path(__file__).resolve().parents[1] / "src")
    times: dict[str, list[float]] = {"base": [], "this": []}
    digests = {}
    for _ in range(args.rounds):
        for name, src in (("base", args.base_src), ("this", here)):
            res = run(src)
            times[name].append(res["per_step"])
            digests[name] = (res["digest"], res["ok"])
    mb, mt = statistics.median(times["base"]), statistics.median(times["this"])
    print(f"| tree | median CPU ms per step ({args.rounds} rounds) | ok steps | positions |")
    print("|---|---|---|---|")
    print(f"| base | {1e3 * mb:.2f} | {digests['base'][1]} | {digests['base'][0][:12]} |")
    print(f"| this | {1e3 * mt:.2f} | {digests['this'][1]} | {digests['this'][0][:12]} |")
    print(f"ratio this/base: {mt / mb:.3f}; positions bit-identical: {digests['base'] == digests['this']}")


if __name__ == "__main__":
    main()
