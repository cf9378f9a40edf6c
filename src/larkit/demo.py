"""``larkit demo``: the paper's experiments on ``pyramid34``, end to end, with a report.

Each sub-experiment is a ``larkit`` command run as a task on the sweep engine (a Dask
local cluster, one worker process per job; :mod:`larkit.sweep.engine`), writing its own
folder; a failure of one, or the loss of its worker (retried once), is recorded in the
report and does not end the demo. The sub-experiments save as they go, so a demo ended early
leaves every finished result readable, and the report is rewritten after each one;
``resume`` reuses the finished sub-experiments and resumes the interrupted ones.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError
from .runio import sigterm_as_interrupt
from .sweep.engine import Attempt, open_client, run_tasks

__all__ = ["DemoSettings", "Experiment", "plan_experiments", "run_demo"]

ROBOT = "pyramid34"
FORCE_ROBOT = "pyramid34-forces"  # pyramid34 with the statics parameters of docs/statics.md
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
        # 'paper' and 'recovery' are the paper-faithful runs (guard off, --min-sigma 0);
        # 'sound' runs under the sound defaults (no guard option given: the guard at its
        # measured floor TOL.sound_sigma, issue 21, docs/soundness.md)
        for method in ("paper", "recovery", "sound"):
            d = out / "locomotion" / f"{cost}-{method}"
            args = ["locomote", settings.robot, "--path", "s-curve", "--cost", cost, "--out", str(d), "--quiet"]
            if method == "paper":
                args.append("--no-recovery")
            if method != "sound":
                args += ["--min-sigma", "0"]
            plan.append(Experiment(f"locomotion/{cost}-{method}", "locomotion", cost, method, (*args, *loco_limit), d))
    # Statics (docs/statics.md): the formation S on pyramid34 with force parameters, its forces
    # measured (method "forces") and then kept within the limits by the step ("force-limits").
    for method, flags in (("forces", ["--no-force-limits"]), ("force-limits", ["--force-limits"])):
        d = out / "forces" / f"formation-{method}"
        args = ["locomote", FORCE_ROBOT, "--path", "s-curve", "--cost", "formation", *flags, "--out", str(d), "--quiet"]
        args += ["--min-sigma", "0"]  # as measured in docs/statics.md: the sound guard off
        plan.append(
            Experiment(f"forces/formation-{method}", "locomotion", "formation", method, (*args, *loco_limit), d)
        )
    for target in TARGETS:
        for method in ("paper", "aligned"):
            d = out / "morph" / f"{target}-{method}"
            args = ["morph", settings.robot, "--target", target, "--placement", method, "--out", str(d), "--quiet"]
            if method == "aligned":  # larkit's improvement: aligned placement and per-vertex scaled descent
                args += ["--descent", "scaled"]
            else:
                args += ["--min-sigma", "0"]  # the paper's morph, guard off
            plan.append(Experiment(f"morph/{target}-{method}", "morph", target, method, (*args, *morph_limit), d))
    # planning (issue 17): the octahedron round a wall through its gap (docs/planning.md)
    d = out / "planning" / "wall-gap"
    args = ["plan", "octahedron", "--scene", "wall-gap", "--out", str(d), "--quiet"]
    budget = ["--max-nodes", "8"] if settings.quick else ["--max-nodes", "60"]
    plan.append(Experiment("planning/wall-gap", "plan", "wall-gap", "astar", (*args, *budget), d))
    return plan


def _larkit(args: list[str] | tuple[str, ...], log: Path) -> tuple[int, float]:
    """``larkit ARGS`` in this (worker) process, its output to ``log``: (exit status, wall s)."""
    from .sweep.worker import run_cli

    rc, wall, _last = run_cli(args, log)
    return rc, wall


def _saved_state(out: Path) -> str:
    """``"done"``, ``"partial"`` (an interrupted run that can be resumed) or ``"none"``."""
    from .sweep.worker import saved_state

    return saved_state(out)


def _run_one(exp: Experiment, settings: DemoSettings) -> dict[str, Any]:
    state = _saved_state(exp.out) if settings.resume else "none"
    if state == "done":
        rc, wall = 0, 0.0
    elif state == "partial" and exp.kind != "plan":  # a plan has no --resume: it is rerun
        rc, wall = _larkit([exp.args[0], "--resume", str(exp.out), "--quiet"], exp.out / "resume.log")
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
    if exp.kind == "locomotion" and traj.exists():
        from .soundness import run_soundness

        try:
            result["soundness"] = run_soundness(traj)
        except Exception as exc:
            result["soundness"] = {"error": f"{exc.__class__.__name__}: {exc}"}
    if exp.kind == "locomotion" and exp.method in S_METHODS and traj.exists():
        result["physics"] = _physics(traj, exp.out / "simulate", state == "done")
    if exp.method.startswith("force") and traj.exists():  # the force history and its figure
        _larkit(["forces", str(traj), "--out", str(exp.out)], exp.out / "forces.log")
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
    by_key = {exp.key: exp for exp in plan}

    def on_attempt(attempt: Attempt) -> bool:
        exp = by_key[attempt.key]
        if attempt.error is not None and attempt.number == 1:  # its worker died or it raised: once more
            progress(f"[retry] {exp.key}: {attempt.error}")
            return True
        res = attempt.value
        if attempt.error is not None:  # a broken sub-experiment is reported, never ends the demo
            res = {"key": exp.key, "kind": exp.kind, "variant": exp.variant, "method": exp.method}
            res["error"] = attempt.error
        results["experiments"].append(res)
        status = res.get("error") or _status_word(res)
        progress(f"[{len(results['experiments'])}/{len(plan)}] {exp.key}: {status} ({res.get('wall_s', 0):.1f} s)")
        write_report(out, results, PAPER, complete=False)
        return False

    with sigterm_as_interrupt():
        try:
            with open_client(workers=max(1, settings.jobs)) as client:
                run_tasks(client, _run_one, [(exp.key, (exp, settings)) for exp in plan], on_attempt, retries=1)
        except KeyboardInterrupt:
            # Closing the cluster stops the running sub-experiments; each saved its frames as
            # it went, so --resume continues them.
            write_report(out, results, PAPER, complete=False)
            progress(f"larkit demo: interrupted; finished results are in {out}; continue with --resume")
            raise
    results["experiments"].sort(key=lambda r: [e.key for e in plan].index(r["key"]))
    results["speed"] = _speed_limit(settings, progress)
    results["wall_time_s"] = time.perf_counter() - t0
    paths = write_report(out, results, PAPER, complete=True)
    progress(f"larkit demo: done in {results['wall_time_s']:.0f} s; report: {paths[0]}")
    return results


#: The S runs that get a physics verdict of their own (MuJoCo replay at speed factor 1).
S_METHODS = ("paper", "recovery", "sound")


def _physics(traj: Path, out: Path, reuse: bool) -> dict[str, Any]:
    """The run's MuJoCo replay at F = 1 (``larkit.sim.simulate``, default options): its
    verdict, why, and the replay's wall time; a finished replay's ``physics.json`` is reused."""
    keys = ("verdict", "reason", "com_error_max_m", "rolls_planned", "rolls_simulated", "wall_time_s")
    done = out / "physics.json"
    try:
        if reuse and done.exists():
            res = json.loads(done.read_text())
        else:
            from .sim.run import SimulateOptions, simulate
            from .trajectory import load_trajectory

            res = simulate(load_trajectory(traj), out, SimulateOptions(figure=False))
        return {k: res.get(k) for k in keys}
    except Exception as exc:  # physics is reported, never ends the demo
        return {"verdict": "not run", "reason": f"{exc.__class__.__name__}: {exc}"}


#: Speed factors replayed in MuJoCo in the demo (a subset: benchmarks/bench_sim.py runs 0.5 to 32).
SPEED_FACTORS = (1.0, 4.0, 16.0)


def _speed_limit(settings: DemoSettings, progress: Callable[[str], None]) -> dict[str, Any]:
    """Replay the paper's S (formation, no recovery; else with recovery) in MuJoCo at a few speed factors."""
    for run in ("formation-paper", "formation-recovery"):
        path = settings.out / "locomotion" / run / "trajectory.npz"
        if path.exists():
            break
    else:
        return {"error": "no formation trajectory to replay"}
    try:
        from .sim.speed import following_limit, plot_speed, speed_sweep
        from .trajectory import load_trajectory

        factors = (1.0, 8.0) if settings.quick else SPEED_FACTORS
        rows = speed_sweep(load_trajectory(path), factors, settings.out / "speed", label=f"{settings.robot} ({run})")
        plot_speed(rows, settings.out / "speed" / "speed.png")
        progress(f"larkit demo: MuJoCo replays of {run} at F = {', '.join(f'{f:g}' for f in factors)}")
        return {"rows": rows, "limit": following_limit(rows), "figure": "speed/speed.png", "source": run}
    except Exception as exc:  # physics is reported, never ends the demo
        return {"error": f"{exc.__class__.__name__}: {exc}"}


def _status_word(res: dict[str, Any]) -> str:
    s = res.get("summary") or {}
    if res["kind"] == "locomotion":
        return "completed" if s.get("completed") else f"stopped ({s.get('stop_reason', 'unknown')})"
    if res["kind"] == "plan":
        if s.get("reached"):
            return f"reached ({s.get('rolls', '?')} rolls)"
        return f"not reached ({s.get('reason', 'unknown')})"
    return f"chamfer {s.get('chamfer_distance', float('nan')):.3f} m"
