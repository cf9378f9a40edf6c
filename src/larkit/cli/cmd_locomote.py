"""``larkit locomote ROBOT``: centre-of-mass control along waypoints (paper section IV).

Exit status: 0 the last waypoint was reached; 1 the run stopped before it (no feasible
step, a step limit) or its trajectory failed the independent check; 2 bad input; 130
interrupted (the trajectory and a summary marked incomplete are saved: ``--resume DIR``).
A thin layer over :func:`larkit.locomote` and :func:`larkit.resume`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..tolerances import TOL

#: The sound guard's measured floor and default (issue 21, ``TOL.sound_sigma``, docs/soundness.md).
DEFAULT_MIN_SIGMA = TOL.sound_sigma

__all__ = [
    "DEFAULTS",
    "add_force_limit_flags",
    "format_summary",
    "parse_fault",
    "parse_terrain",
    "register",
    "run_locomote",
]

#: Defaults of the run options (None in argparse, so --resume can tell what was given).
DEFAULTS: dict[str, Any] = {
    "path": "s-curve",
    "cost": "formation",
    "dt": 0.1,
    "speed": 0.2,
    "max_steps": 3000,
    "waypoint_tol": 0.02,
    "terrain": "flat",
    "fail_actuator": None,
    "no_recovery": False,
    "min_sigma": DEFAULT_MIN_SIGMA,
    "force_limits": None,  # on exactly for a robot with force parameters
    "mu": 0.5,
    "contact_model": "pinned",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "locomote",
        help="drive a robot's centre of mass along waypoints, rolling when it tips (Fig. 3-5)",
        description="Centre-of-mass control along waypoints with quasi-static rolling (paper section IV). Writes "
        "DIR/trajectory.npz, DIR/summary.json, DIR/run.json and the figures as it goes.",
    )
    p.add_argument("robot", nargs="?", help="a built-in robot name or a robot JSON file (not with --resume)")
    p.add_argument("--path", help="'s-curve' (the paper's S, relative to the start) or a CSV/JSON file of x,y")
    p.add_argument("--cost", choices=("min-rate", "sparse", "formation"), help="objective (default formation)")
    p.add_argument("--dt", type=float, help=f"time step, s (default {DEFAULTS['dt']})")
    p.add_argument("--speed", type=float, help=f"centre-of-mass speed, m/s (default {DEFAULTS['speed']})")
    p.add_argument("--max-steps", type=int, help=f"step limit (default {DEFAULTS['max_steps']})")
    p.add_argument(
        "--waypoint-tol", type=float, help=f"waypoint reached within, m (default {DEFAULTS['waypoint_tol']})"
    )
    p.add_argument("--no-recovery", action="store_true", default=None, help="stop at the first infeasible step (paper)")
    p.add_argument("--terrain", help="flat | slope:DEG (rising along +x) | step:H (m, up at 0.25 m past the robot)")
    p.add_argument("--fail-actuator", metavar="K@T", help="actuator K locks at its length from time T (s)")
    p.add_argument(
        "--min-sigma",
        type=float,
        metavar="S",
        help="sound guard: keep sigma_min(H = [R; C]) and the robot's own rigidity (R's (3n-6)-th singular value) "
        f"at or above S at every frame, rolls included (default {DEFAULT_MIN_SIGMA:g}: below it pyramid34's static "
        "forces pass 10x its weight, docs/soundness.md); 0: off, the paper's controller; recorded per frame",
    )
    add_force_options(p)
    p.add_argument("--out", metavar="DIR", help="run directory (default locomote-ROBOT-COST)")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run saved in DIR")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (a sweep of many small runs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no report on stdout")
    p.add_argument(
        "--simulate",
        action="store_true",
        help="then replay the run in MuJoCo (larkit simulate, default options) into DIR/simulate; "
        "exit 1 if it diverges",
    )
    p.set_defaults(func=run_locomote)


def add_force_limit_flags(p: argparse.ArgumentParser) -> None:
    """``--force-limits`` / ``--no-force-limits`` (default None: on for a robot with force
    parameters), shared by locomote, morph, plan and live (issue 21's sound defaults)."""
    p.add_argument(
        "--force-limits",
        action="store_true",
        default=None,
        help="keep every frame statically feasible: actuator force limits, friction cone, contacts that push "
        "(default: on for a robot with force parameters, docs/statics.md)",
    )
    p.add_argument(
        "--no-force-limits",
        dest="force_limits",
        action="store_false",
        help="the force limits off, also for a robot with force parameters",
    )


def add_force_options(p: argparse.ArgumentParser) -> None:
    """``--force-limits``, ``--mu`` and ``--contact-model`` (docs/statics.md), shared with morph."""
    add_force_limit_flags(p)
    p.add_argument("--mu", type=float, help="friction coefficient joint-ground (default 0.5)")
    p.add_argument(
        "--contact-model",
        choices=("pinned", "unilateral"),
        help="statics of the contacts: pinned (default; they may pull) or unilateral (pulling ones lift off)",
    )


def parse_terrain(spec: str, robot_positions: Any) -> Any:
    """``flat`` | ``slope:DEG`` | ``step:H`` to a terrain (see :func:`larkit.locomotion.setup.parse_terrain`)."""
    from ..locomotion.setup import parse_terrain as parse

    return parse(spec, robot_positions)


def parse_fault(spec: str) -> tuple[int, float]:
    """``K@T`` to ``(actuator, time)`` (see :func:`larkit.locomotion.setup.parse_fault`)."""
    from ..locomotion.setup import parse_fault as parse

    return parse(spec)


def _given(args: argparse.Namespace) -> list[str]:
    names = tuple(DEFAULTS)
    return [n for n in names if getattr(args, n) is not None]


def run_locomote(args: argparse.Namespace) -> int:
    from ..api import locomote, resume

    progress = not args.quiet
    if args.resume:
        given = _given(args)
        if args.robot or given or args.out:
            what = "ROBOT" if args.robot else ("--out" if args.out else "--" + given[0].replace("_", "-"))
            raise InputError(f"--resume: {what} cannot be given; the run's own settings (DIR/run.json) are used")
        run = resume(args.resume, kind="locomotion", progress=progress, figures=not args.no_figures)
    else:
        if not args.robot:
            raise InputError("ROBOT: give a built-in robot name or a robot file (or --resume DIR)")
        from ..locomotion.setup import as_robot

        robot = as_robot(args.robot)
        v = {k: (getattr(args, k) if getattr(args, k) is not None else d) for k, d in DEFAULTS.items()}
        out = Path(args.out or f"locomote-{robot.name}-{v['cost']}")
        recovery = not v.pop("no_recovery")
        if v["min_sigma"] == 0:  # --min-sigma 0: the guard off, the paper's controller
            v["min_sigma"] = None
        run = locomote(robot, **v, recovery=recovery, out=out, progress=progress, figures=not args.no_figures)
    assert run.out is not None
    if not args.quiet:
        print(format_summary(run.summary, run.out))
    status = 0 if run.ok else 1
    if args.simulate:
        from .cmd_simulate import simulate_run_folder

        status = max(status, simulate_run_folder(run.out, quiet=args.quiet))
    return status


def format_summary(s: dict[str, Any], out: Path) -> str:
    """A few lines for the terminal."""

    def num(x: Any, fmt: str) -> str:
        return "n/a" if x is None else format(x, fmt)

    head = "completed" if s["completed"] else f"stopped: {s['stop_reason']}"
    lines = [
        f"{s['robot']} {s['cost']}{'' if s['recovery'] else ' (no recovery)'}: {head}; waypoints "
        f"{s['waypoints_reached']}/{s['waypoints_total']}, {s['steps']} steps, {s['rolls']} rolls, "
        f"{s['recoveries']} recoveries",
        f"  CoM distance from the path: rms {num(s['com_path_rms_error_m'], '.3f')} m, "
        f"max {num(s['com_path_max_error_m'], '.3f')} m; largest constraint violation "
        f"{num(s['max_constraint_violation'], '.3g')}",
        f"  step time median {num(s['step_time_median_ms'], '.1f')} ms, wall time {s['wall_time_s']:.1f} s -> {out}",
        "  guards: "
        + (
            f"sigma(H), sigma(R) >= {s['min_sigma']:g} (lowest {num(s.get('sigma_min_lowest'), '.3g')}, "
            f"{num(s.get('sigma_rigidity_lowest'), '.3g')})"
            if s.get("min_sigma") is not None
            else "sigma off (--min-sigma 0, the paper's controller)"
        )
        + ("; force limits on" if s.get("force_limits") else ""),
    ]
    if s["stop_reason"] == "infeasible":
        st = s["stop"]
        lines.append(
            f"  no feasible step at t = {st['time']:.2f} s, CoM {', '.join(f'{c:.3f}' for c in st['com'])}: {st['why']}"
        )
        if st.get("constraints"):
            lines.append("  constraints: " + "; ".join(st["constraints"][:6]))
    return "\n".join(lines)
