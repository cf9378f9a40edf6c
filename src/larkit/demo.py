"""``larkit demo``: the paper's experiments on ``pyramid34``, end to end, with a report.

Each sub-experiment runs as its own ``larkit`` process (two at a time on a 2-core
machine), writing its own folder; a failure or crash of one is recorded in the report
and does not end the demo. The sub-experiments save as they go, so a demo ended early
leaves every finished result readable, and the report is rewritten after each one;
``resume`` reuses the finished sub-experiments and resumes the interrupted ones.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError
from .runio import sigterm_as_interrupt

__all__ = ["DemoSettings", "Experiment", "plan_experiments", "run_demo"]

ROBOT = "pyramid34"
COSTS = ("min-rate", "sparse", "formation")
TARGETS = ("cube", "l-shape")

#: What the paper reports for each experiment (§IV-D and §V), quoted for the report.
PAPER = {
    ("locomotion", "min-rate"): "did not complete: reached a configuration with no feasible step (Fig. 4)",
    ("locomotion", "formation"): "completed the S (Fig. 4)",
    ("locomotion", "sparse"): "proposed (L1 norm of R x_dot), not run",
    ("morph", "cube"): "morphed (Fig. 7); no distances reported; 'susceptible to local minima'",
    ("morph", "l-shape"): "morphed (Fig. 7); no distances reported; 'susceptible to local minima'",
}


@dataclass(frozen=True)
class Experiment:
    """One sub-experiment: a ``larkit`` command line and the folder it writes."""

    key: str
    kind: str  # "locomotion" | "morph" | "plan"
    variant: str  # cost or target
    method: str  # "paper" | "recovery" | "aligned"
    args: tuple[str, ...]
    out: Path


@dataclass
class DemoSettings:
    out: Path
    quick: bool = False  # a reduced demo for tests: few steps and iterations
    jobs: int = 2
    render: bool = True
    resume: bool = False  # reuse finished sub-experiments, resume interrupted ones
    robot: str = ROBOT
    extra: dict[str, Any] = field(default_factory=dict)


def plan_experiments(settings: DemoSettings) -> list[Experiment]:
    """The paper's experiments and larkit's improvements on them, as command lines."""
    out = settings.out
    loco_limit = ["--max-steps", "40"] if settings.quick else []
    morph_limit = ["--iterations", "8"] if settings.quick else []
    plan: list[Experiment] = []
    for cost in COSTS:
        for method in ("paper", "recovery"):
            d = out / "locomotion" / f"{cost}-{method}"
            args = ["locomote", settings.robot, "--path", "s-curve", "--cost", cost, "--out", str(d), "--quiet"]
            if method == "paper":
                args.append("--no-recovery")
            plan.append(Experiment(f"locomotion/{cost}-{method}", "locomotion", cost, method, (*args, *loco_limit), d))
    for target in TARGETS:
        for method in ("paper", "aligned"):
            d = out / "morph" / f"{target}-{method}"
            args = ["morph", settings.robot, "--target", target, "--placement", method, "--out", str(d), "--quiet"]
            if method == "aligned":  # larkit's improvement: aligned placement and per-vertex scaled descent
                args += ["--descent", "scaled"]
            plan.append(Experiment(f"morph/{target}-{method}", "morph", target, method, (*args, *morph_limit), d))
    # planning (issue 17): the octahedron round a wall through its gap (docs/planning.md)
    d = out / "planning" / "wall-gap"
    args = ["plan", "octahedron", "--scene", "wall-gap", "--out", str(d), "--quiet"]
    budget = ["--max-nodes", "8"] if settings.quick else ["--max-nodes", "60"]
    plan.append(Experiment("planning/wall-gap", "plan", "wall-gap", "astar", (*args, *budget), d))
    return plan


# Two single-threaded processes use the two cores better than two processes whose BLAS
# threads fight over them (a pyramid34 step measured 3x slower under oversubscription).
_ENV = {**os.environ, "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


_RUNNING: set[subprocess.Popen] = set()
_RUNNING_LOCK = threading.Lock()
_STOPPING = threading.Event()  # set on interrupt: no new sub-process may start


def _larkit(args: list[str] | tuple[str, ...], log: Path) -> tuple[int, float]:
    t0 = time.perf_counter()
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("w") as fh, _RUNNING_LOCK:
        if _STOPPING.is_set():
            return 130, 0.0
        proc = subprocess.Popen([sys.executable, "-m", "larkit", *args], stdout=fh, stderr=subprocess.STDOUT, env=_ENV)
        _RUNNING.add(proc)
    try:
        rc = proc.wait()
    finally:
        with _RUNNING_LOCK:
            _RUNNING.discard(proc)
    return rc, time.perf_counter() - t0


def _stop_children() -> None:
    """SIGTERM every running sub-experiment: each saves its frames and marks itself incomplete."""
    with _RUNNING_LOCK:
        _STOPPING.set()
        procs = list(_RUNNING)
    for proc in procs:
        proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def _saved_state(out: Path) -> str:
    """``"done"``, ``"partial"`` (an interrupted run that can be resumed) or ``"none"``."""
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, json.JSONDecodeError):
        summary = None
    if summary and summary.get("complete"):
        return "done"
    return "partial" if (out / "trajectory.npz").exists() and (out / "run.json").exists() else "none"


def _run_one(exp: Experiment, settings: DemoSettings) -> dict[str, Any]:
    state = _saved_state(exp.out) if settings.resume else "none"
    if state == "done":
        rc, wall = 0, 0.0
    elif state == "partial" and exp.kind != "plan":  # a plan has no --resume: it is rerun
        command = "locomote" if exp.kind == "locomotion" else "morph"
        rc, wall = _larkit([command, "--resume", str(exp.out), "--quiet"], exp.out / "resume.log")
    else:
        rc, wall = _larkit(exp.args, exp.out / "run.log")
    result: dict[str, Any] = {"key": exp.key, "kind": exp.kind, "variant": exp.variant, "method": exp.method}
    result.update(returncode=rc, wall_s=wall, out=str(exp.out))
    summary_path = exp.out / "summary.json"
    try:
        result["summary"] = json.loads(summary_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        result["summary"] = None
        result["error"] = f"no summary ({exc.__class__.__name__}); see {exp.out / 'run.log'}"
    if rc not in (0, 1) and "error" not in result:
        tail = (exp.out / "run.log").read_text(errors="replace").strip().splitlines()[-1:] or [""]
        result["error"] = f"exit status {rc}: {tail[0]}"
    traj = exp.out / "trajectory.npz"
    result["renders"] = {}
    if settings.render and traj.exists() and state != "done":
        for suffix in (".html", ".gif"):
            target = exp.out / f"animation{suffix}"
            extra = ["--max-frames", "40"] if suffix == ".gif" else ["--max-frames", "400"]
            rc_r, _ = _larkit(["render", str(traj), "--to", str(target), *extra], exp.out / f"render{suffix}.log")
            if rc_r == 0 and target.exists():
                result["renders"][suffix] = str(target)
    elif state == "done":
        result["renders"] = {
            s: str(exp.out / f"animation{s}") for s in (".html", ".gif") if (exp.out / f"animation{s}").exists()
        }
    return result


def run_demo(settings: DemoSettings, progress: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every experiment, write ``report.md``, ``report.html`` and ``results.json``."""
    from .info import robot_summary
    from .report import write_report

    out = settings.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    t0 = time.perf_counter()
    progress(f"larkit demo: analysing {settings.robot}")
    results: dict[str, Any] = {"robot": robot_summary(settings.robot), "experiments": [], "quick": settings.quick}
    plan = plan_experiments(settings)
    progress(f"larkit demo: {len(plan)} experiments, {settings.jobs} at a time, writing {out}")
    write_report(out, results, PAPER, complete=False)
    _STOPPING.clear()
    pool = ThreadPoolExecutor(max_workers=max(1, settings.jobs))
    with sigterm_as_interrupt():
        try:
            futures = {pool.submit(_run_one, exp, settings): exp for exp in plan}
            for done, fut in enumerate(as_completed(futures), start=1):
                exp = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # a broken sub-experiment is reported, never ends the demo
                    res = {
                        "key": exp.key,
                        "kind": exp.kind,
                        "variant": exp.variant,
                        "method": exp.method,
                        "error": repr(exc),
                    }
                results["experiments"].append(res)
                status = res.get("error") or _status_word(res)
                progress(f"[{done}/{len(plan)}] {exp.key}: {status} ({res.get('wall_s', 0):.1f} s)")
                write_report(out, results, PAPER, complete=False)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            _stop_children()
            pool.shutdown(wait=True)
            write_report(out, results, PAPER, complete=False)
            progress(f"larkit demo: interrupted; finished results are in {out}; continue with --resume")
            raise
        finally:
            pool.shutdown(wait=True)
    results["experiments"].sort(key=lambda r: [e.key for e in plan].index(r["key"]))
    results["wall_time_s"] = time.perf_counter() - t0
    paths = write_report(out, results, PAPER, complete=True)
    progress(f"larkit demo: done in {results['wall_time_s']:.0f} s; report: {paths[0]}")
    return results


def _status_word(res: dict[str, Any]) -> str:
    s = res.get("summary") or {}
    if res["kind"] == "locomotion":
        return "completed" if s.get("completed") else f"stopped ({s.get('stop_reason', 'unknown')})"
    return f"chamfer {s.get('chamfer_distance', float('nan')):.3f} m"
