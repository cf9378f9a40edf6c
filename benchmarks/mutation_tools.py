"""mutmut against cosmic-ray on one module, side by side in one run (why the harness uses mutmut).

Both tools mutate ``src/larkit/constraints/ground.py`` and run the same test files against
each mutant, one worker each, in scratch copies of the checkout. Prints one row per tool:
mutants, killed, survived, wall time and mutants per second::

    /tmp/crvenv/bin/pip install cosmic-ray      # a separate venv: cosmic-ray is not a larkit dependency
    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/mutation_tools.py --cosmic-ray /tmp/crvenv/bin/cosmic-ray

Each tool makes its own mutants (different operators), so the counts differ; the time per
mutant is the comparable figure. mutmut forks every mutant's run from one process that has
already imported the tests; cosmic-ray starts the test command anew for each mutant.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = "src/larkit/constraints/ground.py"
TESTS = ("tests/test_constraints.py", "tests/test_constraints_strength.py")


def run_mutmut() -> dict[str, object]:
    out = Path(tempfile.mkdtemp(prefix="larkit-tools-")) / "mutmut.json"
    t0 = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "mutation.py"),
            "--module",
            "constraints-small",
            "--children",
            "1",
            "--mutant",
            "larkit.constraints.ground.*",
            "--json",
            str(out),
        ],
        check=True,
        capture_output=True,
    )
    wall = time.perf_counter() - t0
    status = json.loads(out.read_text())["results"][0]["recheck"]
    shutil.rmtree(out.parent, ignore_errors=True)
    vals = list(status.values())
    return {
        "tool": "mutmut 3 (benchmarks/mutation.py)",
        "mutants": len(vals),
        "killed": sum(v in ("killed", "timeout", "segfault") for v in vals),
        "survived": sum(v == "survived" for v in vals),
        "wall_s": wall,
    }


def run_cosmic_ray(exe: str) -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix="larkit-cr-") as tmp:
        work = Path(tmp)
        for d in ("src", "tests", "benchmarks"):
            shutil.copytree(ROOT / d, work / d, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        shutil.copy(ROOT / "pyproject.toml", work / "pyproject.toml")
        tests = " ".join(TESTS)
        (work / "cr.toml").write_text(
            "[cosmic-ray]\n"
            f'module-path = "{TARGET}"\n'
            "timeout = 120.0\n"
            "excluded-modules = []\n"
            f'test-command = "{sys.executable} -m pytest -x -q -p no:cacheprovider {tests}"\n'
            '[cosmic-ray.distributor]\nname = "local"\n'
        )
        # the scratch copy's src first on the path, ahead of the editable install of the checkout
        env = {**os.environ, "PYTHONPATH": str(work / "src"), "OPENBLAS_NUM_THREADS": "1", "RAYON_NUM_THREADS": "1"}
        t0 = time.perf_counter()
        subprocess.run([exe, "init", "cr.toml", "s.sqlite"], cwd=work, env=env, check=True, capture_output=True)
        subprocess.run([exe, "exec", "cr.toml", "s.sqlite"], cwd=work, env=env, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        with sqlite3.connect(work / "s.sqlite") as db:
            outcomes = [r[0] for r in db.execute("SELECT test_outcome FROM work_results")]
    return {
        "tool": "cosmic-ray (local distributor)",
        "mutants": len(outcomes),
        "killed": sum(o == "KILLED" for o in outcomes),
        "survived": sum(o == "SURVIVED" for o in outcomes),
        "wall_s": wall,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cosmic-ray", default=shutil.which("cosmic-ray"), help="the cosmic-ray executable")
    args = ap.parse_args(argv)
    if not args.cosmic_ray:
        print("cosmic-ray not found: install it in a separate venv and pass --cosmic-ray PATH", file=sys.stderr)
        return 2
    rows = [run_mutmut(), run_cosmic_ray(args.cosmic_ray)]
    print(f"{TARGET} against {', '.join(TESTS)}; load average {os.getloadavg()[0]:.1f}")
    print("| tool | mutants | killed | survived | wall (s) | mutants/s | s/mutant |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        w, n = float(r["wall_s"]), int(r["mutants"])  # type: ignore[arg-type]
        print(f"| {r['tool']} | {n} | {r['killed']} | {r['survived']} | {w:.0f} | {n / w:.2f} | {w / n:.2f} |")
    ratio = (float(rows[1]["wall_s"]) / int(rows[1]["mutants"])) / (float(rows[0]["wall_s"]) / int(rows[0]["mutants"]))  # type: ignore[arg-type]
    print(f"time per mutant, cosmic-ray / mutmut: {ratio:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
