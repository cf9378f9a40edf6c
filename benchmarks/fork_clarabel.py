"""Does a clarabel solve work in a child forked after the parent has solved? (Why the
mutation harness sets ``RAYON_NUM_THREADS=1``.)

Solves one QP in this process, forks, solves it again in the child with a 20 s alarm, and
prints the child's outcome, once with rayon's default pool and once with one thread (each
case in a fresh interpreter, as the pool size is fixed at the first solve)::

    .venv/bin/python benchmarks/fork_clarabel.py
"""

from __future__ import annotations

import os
import subprocess
import sys

CHILD = r"""
import os, signal, sys, time
import numpy as np
from larkit.qp import QPProblem, solve_qp
import scipy.sparse as sp
rng = np.random.default_rng(0)
n, r = 400, 120
M = rng.standard_normal((n, n)) / np.sqrt(n)
prob = QPProblem(P=sp.csr_matrix(M @ M.T + np.eye(n)), q=rng.standard_normal(n),
                 G=sp.csr_matrix(rng.standard_normal((r, n))), h=np.ones(r))
solve_qp(prob, "clarabel")
pid = os.fork()
if pid == 0:
    signal.alarm(20)
    t = time.perf_counter()
    solve_qp(prob, "clarabel")
    print(f"solved in {time.perf_counter() - t:.2f} s", flush=True)
    os._exit(0)
_, status = os.waitpid(pid, 0)
if os.WIFSIGNALED(status):
    print(f"hung: killed by signal {os.WTERMSIG(status)} (the 20 s alarm)")
"""


def main() -> int:
    print("| RAYON_NUM_THREADS | forked child's clarabel solve |")
    print("|---|---|")
    for threads in (None, "1"):
        env = {k: v for k, v in os.environ.items() if k != "RAYON_NUM_THREADS"}
        if threads:
            env["RAYON_NUM_THREADS"] = threads
        out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=120)
        print(f"| {threads or 'unset'} | {(out.stdout.strip() or out.stderr.strip().splitlines()[-1])} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
