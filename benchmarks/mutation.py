"""Mutation testing of larkit's safety-critical modules, one module at a time.

Each module's mutants (made by mutmut) run against the test files that cover it, in a
scratch copy of the checkout, so a run never touches the work tree. Prints a table per
module: mutants, killed, survived, timeouts, survivors explained as equivalent in
``tests/mutation_equivalents/<module>.toml``, and the score ``(killed + timeout + equivalent) /
mutants``. Not part of the default test run (see ``docs/testing.md``)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/mutation.py            # every module
    .venv/bin/python benchmarks/mutation.py --module checker --list-survivors  # one module
    .venv/bin/python benchmarks/mutation.py --json out/mutation.json

Why mutmut: on this 2-core machine it ran 4.5 mutants/s on ``constraints/segments.py``
against its test file (fork-based workers reuse the collected test session), and it
selects, per mutant, only the tests that reached the mutated function.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENTS = ROOT / "tests" / "mutation_equivalents"  # one <module>.toml per module


@dataclass(frozen=True)
class Module:
    name: str
    sources: tuple[str, ...]  # globs under ROOT
    tests: tuple[str, ...]  # test files under ROOT
    default: bool = True  # False: a part of another module, run only when named with --module


#: The safety-critical modules of issue 22 and the tests that cover each.
MODULES = (
    Module(
        "constraints",
        ("src/larkit/constraints/*.py",),
        (
            "tests/test_constraints.py",
            "tests/test_segments.py",
            "tests/test_broadphase.py",
            "tests/test_sweep.py",
            "tests/test_obstacles.py",
            "tests/test_force_constraints.py",
            "tests/test_constraints_strength.py",
            "tests/test_constraints_kernels.py",
            "tests/test_constraints_blocks.py",
            "tests/test_segments_strength.py",
            "tests/test_constraints_core_mutants.py",
            "tests/test_sweep_mutants.py",
            "tests/test_broadphase_mutants.py",
            "tests/test_broadphase_float32.py",
            "tests/test_segments_mutants.py",
            "tests/test_block_mutants.py",
            "tests/test_block_csr.py",
            "tests/test_obstacles_mutants.py",
            "tests/test_clearance_mutants.py",
        ),
    ),
    Module(
        "certification",
        ("src/larkit/step/certify.py",),
        # test_step.py and test_sweep.py also reach certify.py, but through whole steps
        # (~60 s of CPU per surviving mutant on this machine): the files below test it.
        (
            "tests/test_between_steps.py",
            "tests/test_certify_strength.py",
            "tests/test_certify_kernels.py",
            "tests/test_certify_angles.py",
        ),
    ),
    # check_common.py and check_obstacles.py hold the checker's pair search and obstacle check.
    Module(
        "checker",
        (
            "src/larkit/check.py",
            "src/larkit/check_between.py",
            "src/larkit/check_common.py",
            "src/larkit/check_obstacles.py",
        ),
        (
            "tests/test_check.py",
            "tests/test_check_between.py",
            "tests/test_check_strength.py",
            "tests/test_check_full.py",
            "tests/test_check_mutants.py",
            "tests/test_check_degenerate.py",
            "tests/test_check_between_place.py",
        ),
    ),
    Module(
        "rolling-contacts",
        ("src/larkit/locomotion/rolling.py", "src/larkit/locomotion/contacts.py"),
        ("tests/test_rolling.py", "tests/test_contacts.py", "tests/test_rolling_strength.py"),
    ),
    # The constraints split by the tests that cover each part (a mutant runs only the tests
    # reaching its function; these lists keep the step-level tests of the whole module out).
    Module(
        "constraints-core",
        tuple(
            f"src/larkit/constraints/{f}.py" for f in ("segments", "ground", "lengths", "angles", "bisection", "subset")
        ),
        ("tests/test_constraints.py", "tests/test_segments.py", "tests/test_constraints_strength.py"),
        default=False,
    ),
    # The smaller constraint files against the tests reaching them (a short run on a loaded machine).
    Module(
        "constraints-small",
        tuple(f"src/larkit/constraints/{f}.py" for f in ("ground", "lengths", "bisection", "subset")),
        ("tests/test_constraints.py", "tests/test_constraints_strength.py", "tests/test_constraints_kernels.py"),
        default=False,
    ),
    Module(
        "constraints-segments",
        ("src/larkit/constraints/segments.py",),
        (
            "tests/test_segments.py",
            "tests/test_constraints.py",
            "tests/test_constraints_strength.py",
            "tests/test_constraints_kernels.py",
            "tests/test_segments_strength.py",
            "tests/test_segments_mutants.py",
        ),
        default=False,
    ),
    Module(
        "constraints-obstacles",
        ("src/larkit/constraints/obstacles.py",),
        (
            "tests/test_obstacles.py",
            "tests/test_constraints.py",
            "tests/test_obstacles_strength.py",
            "tests/test_obstacles_mutants.py",
        ),
        default=False,
    ),
    # certify_motion, the broad phase and the assembly against the tests reaching them
    # (re-checks of their survivors without the step-level tests of the whole module).
    Module(
        "constraints-sweep",
        tuple(f"src/larkit/constraints/{f}.py" for f in ("sweep", "broadphase", "_core")),
        (
            "tests/test_sweep.py",
            "tests/test_broadphase.py",
            "tests/test_constraints.py",
            "tests/test_constraints_blocks.py",
            "tests/test_sweep_mutants.py",
            "tests/test_broadphase_mutants.py",
            "tests/test_broadphase_float32.py",
            "tests/test_constraints_core_mutants.py",
        ),
        default=False,
    ),
    Module(
        "qp-schur",
        ("src/larkit/qp/schur.py",),
        ("tests/test_qp.py", "tests/test_qp_strength.py", "tests/test_qp_warm.py"),
    ),
    # Statics: the equilibrium solve, its sensitivity and the carrying SOCP (figure.py draws;
    # history.py tabulates per frame for ``larkit forces``).
    Module(
        "statics",
        ("src/larkit/statics/equilibrium.py", "src/larkit/statics/sensitivity.py", "src/larkit/statics/carrying.py"),
        (
            "tests/test_statics.py",
            "tests/test_step_static.py",
            "tests/test_carrying.py",
            "tests/test_statics_strength.py",
            "tests/test_carrying_inputs.py",
        ),
    ),
)


def _files(patterns: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    for pat in patterns:
        out += sorted(str(p.relative_to(ROOT)) for p in ROOT.glob(pat) if p.name != "__init__.py" or "*" not in pat)
    return out


def _pyproject_for(module: Module, sources: list[str], tests: list[str]) -> str:
    text = (ROOT / "pyproject.toml").read_text()
    text = re.sub(r"\n\[tool\.mutmut\][^\[]*", "\n", text)
    # The project's default addopts deselect slow tests: mutants run the default set.
    cfg = [
        "",
        "[tool.mutmut]",
        'source_paths = ["src/larkit"]',
        # tests/test_step.py loads benchmarks/bench_step.py (its reference step).
        'also_copy = ["benchmarks"]',
        f"only_mutate = {json.dumps(sources)}",
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
        'pytest_add_cli_args = ["-x", "-q", "-p", "no:cacheprovider"]',
        "",
    ]
    return text + "\n".join(cfg)


def _match(name: str, patterns: list[str]) -> bool:
    import fnmatch

    return any(name == p or fnmatch.fnmatch(name, p) for p in patterns)


def load_equivalents() -> dict[str, str]:
    """Mutant name -> the reason it cannot change behaviour."""
    out: dict[str, str] = {}
    for path in sorted(EQUIVALENTS.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        out.update({str(k): str(v) for k, v in data.get("equivalent", {}).items()})
    return out


def _sync(src: Path, dst: Path) -> None:
    """Make ``dst`` a copy of ``src`` (modification times kept, files gone from ``src`` removed).

    mutmut regenerates a file's mutants only when its source is newer than them, and re-runs
    only the verdicts that a changed function or test file can change: kept times let a
    persistent work directory resume.
    """
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    if dst.exists():
        wanted = {p.relative_to(src) for p in src.rglob("*")}
        for p in sorted(dst.rglob("*"), reverse=True):
            if p.relative_to(dst) not in wanted and "__pycache__" not in p.parts:
                p.unlink() if p.is_file() or p.is_symlink() else shutil.rmtree(p)
    shutil.copytree(src, dst, ignore=ignore, dirs_exist_ok=True)


def run_module(
    module: Module,
    *,
    children: int,
    only: list[str] | None = None,
    show: bool = False,
    workdir: Path | None = None,
) -> dict[str, object]:
    sources, tests = _files(module.sources), [t for t in module.tests if (ROOT / t).exists()]
    if not sources or not tests:
        return {"module": module.name, "skipped": "no sources or no tests in this checkout"}
    with contextlib.ExitStack() as stack:
        if workdir is None:
            work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix=f"larkit-mut-{module.name}-")))
        else:  # persistent: a later run resumes, re-running only what the changes since can alter
            work = workdir / module.name
            work.mkdir(parents=True, exist_ok=True)
        for d in ("src", "tests", "benchmarks"):
            _sync(ROOT / d, work / d)
        config = _pyproject_for(module, sources, tests)
        if not (work / "pyproject.toml").exists() or (work / "pyproject.toml").read_text() != config:
            (work / "pyproject.toml").write_text(config)
        # mutmut forks each mutant's test run from a process that has already run the tests.
        # Clarabel's rayon thread pool does not survive a fork: the child waits forever on
        # the parent's pool and is killed as a "timeout", which mutmut counts as killed.
        # With one rayon thread there is no pool to lose (OpenBLAS likewise).
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "RAYON_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
        t0 = time.perf_counter()
        # its own process group: a stop ends mutmut and every forked worker, not only mutmut
        proc = subprocess.Popen(
            [sys.executable, "-m", "mutmut", "run", "--max-children", str(children), *(only or [])],
            cwd=work,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            out, err = proc.communicate()
            run = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
        except KeyboardInterrupt:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            # mutmut records each mutant's verdict as it goes (mutants/**/*.meta); keep them
            # outside the scratch copy so a stopped run's table can still be read (--from-meta)
            kept = ROOT / "out" / f"mutation-partial-{module.name}"
            if workdir is not None:
                print(f"interrupted: a run with --workdir {workdir} (without --mutant) resumes", file=sys.stderr)
            elif (work / "mutants").is_dir():
                shutil.rmtree(kept, ignore_errors=True)
                shutil.copytree(work / "mutants", kept, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
                print(
                    f"interrupted: the mutants checked so far are kept in {kept}; table: --module {module.name} "
                    f"--from-meta {kept}",
                    file=sys.stderr,
                )
            raise
        wall = time.perf_counter() - t0
        if run.returncode != 0:
            tail = (run.stdout + run.stderr).strip().splitlines()[-5:]
            return {"module": module.name, "error": " | ".join(tail)}
        subprocess.run([sys.executable, "-m", "mutmut", "export-cicd-stats"], cwd=work, env=env, capture_output=True)
        stats = json.loads((work / "mutants" / "mutmut-cicd-stats.json").read_text())
        res = subprocess.run(
            [sys.executable, "-m", "mutmut", "results"], cwd=work, env=env, capture_output=True, text=True
        )
        survivors = sorted(
            line.split(":")[0].strip() for line in res.stdout.splitlines() if line.strip().endswith(": survived")
        )
        # every status, not only the survivors ("results --all"): re-checks and per-file rows
        res = subprocess.run(
            [sys.executable, "-m", "mutmut", "results", "--all", "true"],
            cwd=work,
            env=env,
            capture_output=True,
            text=True,
        )
        status = dict((k.strip(), v.strip()) for k, _, v in (ln.rpartition(":") for ln in res.stdout.splitlines()) if k)
        if only:
            chosen = {n: status[n] for n in sorted(status) if _match(n, only)}
            shown = {}
            if show:  # each chosen mutant's diff (to re-check a listed equivalent after renumbering)
                for n in chosen:
                    out = subprocess.run(
                        [sys.executable, "-m", "mutmut", "show", n], cwd=work, env=env, capture_output=True, text=True
                    ).stdout
                    diff = [ln for ln in out.splitlines() if ln[:1] in "+-" and ln[:3] not in ("+++", "---")]
                    shown[n] = "\n".join(diff)
            return {"module": module.name, "recheck": chosen, "shown": shown}
    return {
        "module": module.name,
        "sources": sources,
        "tests": tests,
        "stats": stats,
        "survivors": survivors,
        "status": status,
        "wall_s": wall,
    }


def file_rows(result: dict[str, object], equivalents: dict[str, str]) -> list[dict[str, object]]:
    """One row per source file of a module, from every mutant's status (names carry the file's module path)."""
    status = result.get("status")
    if not isinstance(status, dict):
        return []
    groups: dict[str, dict[str, int]] = {}
    for name, st in status.items():
        mod = name.split(".x_")[0] if ".x_" in name else name.rsplit(".", 1)[0]
        g = groups.setdefault(mod, {"mutants": 0, "killed": 0, "survived": 0, "equivalent": 0, "no_tests": 0})
        g["mutants"] += 1
        if st in ("killed", "timeout", "segfault"):
            g["killed"] += 1
        elif st == "survived":
            g["equivalent" if name in equivalents else "survived"] += 1
        elif st == "no tests":
            g["no_tests"] += 1
    rows = []
    for mod, g in sorted(groups.items()):
        caught = g["killed"] + g["equivalent"]
        rows.append({"module": mod, **g, "score": caught / g["mutants"] if g["mutants"] else float("nan")})
    return rows


def meta_result(module: Module, mutants_dir: Path, only: list[str] | None = None) -> dict[str, object]:
    """A run's results read from mutmut's own per-mutant records (``mutants/**/*.meta``),
    finished or not: for a run stopped before its end (a copy of its ``mutants/``
    directory), the mutants not yet checked are counted apart, never as killed. ``only``
    (fnmatch patterns) restricts the count to those mutants."""
    from mutmut.__main__ import status_by_exit_code

    status: dict[str, str] = {}
    for meta in sorted(mutants_dir.rglob("*.meta")):
        for name, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            if only is None or _match(name, only):
                status[name] = status_by_exit_code[code]
    survivors = sorted(n for n, v in status.items() if v == "survived")
    return {
        "module": module.name,
        "stats": _tally(status),
        "survivors": survivors,
        "wall_s": float("nan"),
        "status": status,
    }


def _tally(status: dict[str, str]) -> dict[str, int]:
    count = {k: sum(1 for v in status.values() if v == k) for k in set(status.values())}
    return {
        "total": len(status) - count.get("not checked", 0),
        "killed": count.get("killed", 0),
        "survived": count.get("survived", 0),
        "timeout": count.get("timeout", 0),
        "segfault": count.get("segfault", 0),
        "no_tests": count.get("no tests", 0),
        "not_checked": count.get("not checked", 0),
    }


def combine(before: dict[str, object], rechecks: list[dict[str, str]]) -> dict[str, object]:
    """``before`` (a :func:`meta_result`) after re-checks (``--mutant`` runs' ``recheck``
    dicts) with later tests: each re-checked mutant of ``before`` takes its latest status;
    names outside ``before`` are left out, so both count the same mutants. Valid when tests
    were only added or made stricter in between (a kill stands)."""
    status = {n: v for n, v in before["status"].items() if v != "not checked"}  # type: ignore[union-attr]
    for rc in rechecks:
        status.update({n: v for n, v in rc.items() if n in status})
    survivors = sorted(n for n, v in status.items() if v == "survived")
    stats = {**_tally(status), "not_checked": before["stats"]["not_checked"]}  # type: ignore[index]
    return {**before, "stats": stats, "survivors": survivors, "status": status}


def score_row(result: dict[str, object], equivalents: dict[str, str]) -> dict[str, object]:
    stats = result["stats"]
    assert isinstance(stats, dict)
    survivors = result["survivors"]
    assert isinstance(survivors, list)
    equivalent = [s for s in survivors if s in equivalents]
    total = int(stats["total"])
    caught = int(stats["killed"]) + int(stats["timeout"]) + int(stats["segfault"]) + len(equivalent)
    return {
        "module": result["module"],
        "mutants": total,
        "killed": int(stats["killed"]) + int(stats["timeout"]) + int(stats["segfault"]),
        "survived": len(survivors) - len(equivalent),
        "equivalent": len(equivalent),
        "no_tests": int(stats["no_tests"]),
        "score": caught / total if total else float("nan"),
        "wall_s": result["wall_s"],
    }


def _wall(seconds: float) -> str:
    return f"{seconds:.0f}" if seconds == seconds else "–"  # NaN: read from records, not timed


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--module", action="append", choices=[m.name for m in MODULES], help="only these modules")
    ap.add_argument("--children", type=int, default=2, help="parallel mutant workers (default 2)")
    ap.add_argument("--list-survivors", action="store_true", help="print the unexplained survivors")
    ap.add_argument("--by-file", action="store_true", help="also print one row per source file of each module")
    ap.add_argument("--show", action="store_true", help="with --mutant: also print each mutant's diff")
    ap.add_argument("--json", type=Path, help="also write the results here")
    ap.add_argument(
        "--workdir",
        type=Path,
        help="keep each module's scratch copy in WORKDIR/MODULE: a stopped run resumes, and a run after new "
        "tests re-checks only the verdicts they can change; mutants named with --mutant are always re-run "
        "(default: a temporary copy per run)",
    )
    ap.add_argument(
        "--mutant",
        action="append",
        help="re-check only these mutants (names or fnmatch patterns, with one --module): print each one's status",
    )
    ap.add_argument(
        "--recheck",
        type=Path,
        action="append",
        help="with --from-meta: the --json of a --mutant re-check run; its statuses replace the run's",
    )
    ap.add_argument(
        "--from-meta",
        type=Path,
        help="with one --module: the table of a (possibly stopped) run from a copy of its mutants/ directory",
    )
    args = ap.parse_args(argv)
    # A job started in the background by a non-interactive shell inherits SIGINT ignored, and
    # `kill` sends SIGTERM: both stop the run as Ctrl-C does, keeping what it checked.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    equivalents = load_equivalents()
    chosen = [m for m in MODULES if (m.name in args.module if args.module else m.default)]
    rows, results = [], []
    print("| module | mutants | killed | survived | equivalent | no tests | score | wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for module in chosen:
        if args.from_meta:
            result = meta_result(module, args.from_meta, args.mutant)
            if args.recheck:
                # a --mutant run's statuses, or a (stopped) re-check run's records read by --from-meta
                rcs = [
                    r["recheck"] if "recheck" in r else {n: v for n, v in r["status"].items() if v != "not checked"}
                    for f in args.recheck
                    for r in json.loads(f.read_text())["results"]
                    if "recheck" in r or "status" in r
                ]
                result = combine(result, rcs)
            print(f"    (from {args.from_meta}: {result['stats']['not_checked']} mutants not checked, not counted)")  # type: ignore[index]
        else:
            result = run_module(module, children=args.children, only=args.mutant, show=args.show, workdir=args.workdir)
        results.append(result)
        if "recheck" in result:
            for name, status in result["recheck"].items():  # type: ignore[union-attr]
                print(f"    {name}: {status}")
                for ln in str(result.get("shown", {}).get(name, "")).splitlines():  # type: ignore[union-attr]
                    print(f"        {ln}")
            continue
        if "stats" not in result:
            print(f"| {module.name} | – | – | – | – | – | {result.get('skipped') or result.get('error')} | – |")
            continue
        row = score_row(result, equivalents)
        rows.append(row)
        print(
            f"| {row['module']} | {row['mutants']} | {row['killed']} | {row['survived']} | {row['equivalent']} "
            f"| {row['no_tests']} | {100 * float(row['score']):.1f} % | {_wall(float(row['wall_s']))} |",
            flush=True,
        )
        if args.by_file:
            for fr in file_rows(result, equivalents):
                print(
                    f"|   {fr['module']} | {fr['mutants']} | {fr['killed']} | {fr['survived']} | {fr['equivalent']} "
                    f"| {fr['no_tests']} | {100 * float(fr['score']):.1f} % | |",
                    flush=True,
                )
        if args.list_survivors:
            for s in result["survivors"]:  # type: ignore[union-attr]
                if s not in equivalents:
                    print(f"    survived: {s}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except KeyboardInterrupt:  # the checked mutants were kept (see run_module)
        raise SystemExit(130) from None
