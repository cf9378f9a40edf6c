"""``larkit locomote ROBOT``: centre-of-mass control along waypoints (paper section IV).

Exit status: 0 the last waypoint was reached; 1 the run stopped before it (no feasible
step, a step limit) or its trajectory failed the independent check; 2 bad input; 130
interrupted (the trajectory and a summary marked incomplete are saved: ``--resume DIR``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..tolerances import TOL

#: The sound guard's default floor (issue 21, ``TOL.sound_sigma``); ``--min-sigma 0``: off.
DEFAULT_MIN_SIGMA = TOL.sound_sigma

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
    "force_limits": False,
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
        f"at or above S at every frame, rolls included (default {DEFAULT_MIN_SIGMA:g}: below it pyramid34's "
        "static forces pass 10x its weight); 0: off, the paper's controller; recorded per frame",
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


def add_force_options(p: argparse.ArgumentParser) -> None:
    """``--force-limits``, ``--mu`` and ``--contact-model`` (docs/statics.md), shared with morph."""
    p.add_argument(
        "--force-limits",
        action="store_true",
        default=None,
        help="keep every frame statically feasible: actuator force limits, friction cone, contacts that push",
    )
    p.add_argument("--mu", type=float, help="friction coefficient joint-ground (default 0.5)")
    p.add_argument(
        "--contact-model",
        choices=("pinned", "unilateral"),
        help="statics of the contacts: pinned (default; they may pull) or unilateral (pulling ones lift off)",
    )


def parse_terrain(spec: str, robot_positions: Any) -> Any:
    """``flat`` | ``slope:DEG`` | ``step:H`` to a terrain (None for flat)."""
    from ..terrain import Slope, Step

    kind, _, value = spec.partition(":")
    if kind == "flat" and not value:
        return None
    if kind in ("slope", "step") and value:
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"--terrain {spec}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise InputError(f"--terrain {spec}: must be finite")
        if kind == "slope":
            if not -60.0 < number < 60.0:
                raise InputError(f"--terrain {spec}: slope angle must be in (-60, 60) degrees")
            return Slope.from_angle(math.radians(number))
        if not 0 < abs(number) <= 1.0:
            raise InputError(f"--terrain {spec}: step height must be nonzero and at most 1 m")
        return Step(height_m=number, position=float(robot_positions[:, 0].max()) + 0.25, ramp=0.05)
    raise InputError(f"--terrain {spec!r}: expected flat, slope:DEG or step:H")


def parse_fault(spec: str) -> tuple[int, float]:
    """``K@T`` (or ``K``, failing from the start) to ``(actuator, time)``."""
    k, _, t = spec.partition("@")
    try:
        actuator = int(k)
        when = float(t) if t else 0.0
    except ValueError:
        raise InputError(f"--fail-actuator {spec!r}: expected K@T (an actuator index and a time in s)") from None
    if actuator < 0 or not math.isfinite(when) or when < 0:
        raise InputError(f"--fail-actuator {spec!r}: K must be >= 0 and T a time >= 0 s")
    return actuator, when


def _given(args: argparse.Namespace) -> list[str]:
    names = tuple(DEFAULTS)
    return [n for n in names if getattr(args, n) is not None]


def run_locomote(args: argparse.Namespace) -> int:
    import numpy as np

    from ..locomotion.controller import LocomotionOptions
    from ..locomotion.paths import resolve_path
    from ..locomotion.rundir import resume_locomotion, run_locomotion

    progress = not args.quiet
    if args.resume:
        given = _given(args)
        if args.robot or given or args.out:
            what = "ROBOT" if args.robot else ("--out" if args.out else "--" + given[0].replace("_", "-"))
            raise InputError(f"--resume: {what} cannot be given; the run's own settings (DIR/run.json) are used")
        summary = resume_locomotion(args.resume, progress=progress, figures=not args.no_figures)
        out = Path(args.resume)
    else:
        if not args.robot:
            raise InputError("ROBOT: give a built-in robot name or a robot file (or --resume DIR)")
        from ..robot_io import resolve_robot

        robot = resolve_robot(args.robot)
        v = {k: (getattr(args, k) if getattr(args, k) is not None else d) for k, d in DEFAULTS.items()}
        fault = parse_fault(v["fail_actuator"]) if v["fail_actuator"] else (None, 0.0)
        options = LocomotionOptions(
            cost=v["cost"],
            dt=v["dt"],
            speed=v["speed"],
            max_steps=v["max_steps"],
            waypoint_tol=v["waypoint_tol"],
            recovery=not v["no_recovery"],
            fail_actuator=fault[0],
            fail_time=fault[1],
            min_sigma=None if v["min_sigma"] == 0 else v["min_sigma"],
            force_limits=bool(v["force_limits"]),
            mu=v["mu"],
            contact_model=v["contact_model"],
        )
        options.check(robot)
        terrain = parse_terrain(v["terrain"], robot.positions)
        spec = v["path"]
        if spec != "s-curve":
            resolve_path(spec, np.zeros(2))  # a bad waypoint file fails before the run starts
        out = Path(args.out or f"locomote-{robot.name}-{options.cost}")
        summary = run_locomotion(
            robot,
            lambda com: resolve_path(spec, com),
            options,
            out,
            terrain=terrain,
            progress=progress,
            figures=not args.no_figures,
        )
    if not args.quiet:
        print(format_summary(summary, out))
    status = 0 if summary.get("completed") and summary.get("check_ok") is not False else 1
    if getattr(args, "simulate", False):
        from .cmd_simulate import simulate_run_folder

        status = max(status, simulate_run_folder(out, quiet=args.quiet))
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
        ),
    ]
    if s["stop_reason"] == "infeasible":
        st = s["stop"]
        lines.append(
            f"  no feasible step at t = {st['time']:.2f} s, CoM {', '.join(f'{c:.3f}' for c in st['com'])}: {st['why']}"
        )
        if st.get("constraints"):
            lines.append("  constraints: " + "; ".join(st["constraints"][:6]))
    return "\n".join(lines)
