"""``larkit simulate TRAJ``: replay a trajectory in MuJoCo and certify that it really happens.

Exit status: 0 the robot follows the plan; 1 it diverges (the reason is printed and in
``physics.json``); 2 bad input; 130 interrupted (the frames simulated so far are saved).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="replay a trajectory's actuator lengths in MuJoCo and certify it (simulated.npz, physics.json)",
        description=(
            "Play the trajectory's lengths L(t) as MuJoCo actuator targets (time scaled by --speed-factor), hold "
            "the last lengths while the robot settles, and compare what it does with the plan. Writes "
            "DIR/simulated.npz (the trajectory format: render, check and forces read it), DIR/physics.json and "
            "DIR/physics.png. Exit status: 0 follows, 1 diverges, 2 bad input, 130 interrupted."
        ),
    )
    p.add_argument("trajectory", help="a trajectory .npz written by larkit (needs 'lengths')")
    p.add_argument("--mu", type=float, default=0.5, help="ground friction coefficient (default 0.5)")
    p.add_argument("--speed-factor", type=float, default=1.0, metavar="F", help="run the plan F times faster (> 0)")
    p.add_argument("--settle", type=float, default=2.0, metavar="S", help="seconds held after the last frame")
    p.add_argument("--stiffness", type=float, metavar="K", help="actuator stiffness, N/m (default 1e6)")
    p.add_argument("--timestep", type=float, metavar="DT", help="MuJoCo time step, s (default 5e-4)")
    p.add_argument("--com-tol", type=float, metavar="M", help="CoM error that means diverging, m (default 0.1 L)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: TRAJ's folder / simulate-F)")
    p.add_argument("--no-figure", action="store_true", help="skip physics.png")
    p.add_argument("--quiet", action="store_true", help="no report on stdout")
    p.set_defaults(func=run_simulate)


def options_from_args(args: argparse.Namespace) -> Any:
    """The :class:`larkit.sim.SimulateOptions` of the command line (checked)."""
    from ..errors import InputError
    from ..sim import MetricOptions, SimParams, SimulateOptions

    params = SimParams()
    if args.stiffness is not None:
        if not (math.isfinite(args.stiffness) and args.stiffness > 0):
            raise InputError(f"--stiffness: must be a number of N/m > 0, got {args.stiffness}")
        params = params.with_(stiffness=args.stiffness)
    if args.timestep is not None:
        if not (math.isfinite(args.timestep) and 0 < args.timestep <= 0.01):
            raise InputError(f"--timestep: must be a time in (0, 0.01] s, got {args.timestep}")
        params = params.with_(timestep=args.timestep)
    metrics = MetricOptions()
    if args.com_tol is not None:
        if not (math.isfinite(args.com_tol) and args.com_tol > 0):
            raise InputError(f"--com-tol: must be a distance > 0 m, got {args.com_tol}")
        metrics = MetricOptions(com_tol_m=args.com_tol)
    return SimulateOptions(
        mu=args.mu,
        speed_factor=args.speed_factor,
        settle_s=args.settle,
        params=params,
        metrics=metrics,
        figure=not args.no_figure,
    ).check()


def run_simulate(args: argparse.Namespace) -> int:
    from ..sim import simulate
    from ..trajectory import load_trajectory

    options = options_from_args(args)  # bad options fail before the file is read
    traj = load_trajectory(args.trajectory)
    out = Path(args.out) if args.out else Path(args.trajectory).parent / f"simulate-{options.speed_factor:g}"
    result = simulate(traj, out, options, where=str(args.trajectory))
    if not args.quiet:
        print(format_physics(result, out))
    return 0 if result["verdict"] == "follows" else 1


def format_physics(r: dict[str, Any], out: Path) -> str:
    """A few lines for the terminal."""
    clearance = "n/a" if r["min_clearance_m"] is None else f"{r['min_clearance_m']:.4f} m"
    return "\n".join(
        [
            f"{r['verdict']} (speed factor {r['speed_factor']:g}, mu {r['mu']:g}): {r['reason']}",
            f"  CoM error max {r['com_error_max_m']:.3f} m, final {r['com_error_final_m']:.3f} m; rolls planned "
            f"{r['rolls_planned']}, simulated {r['rolls_simulated']}; max slip {r['max_slip_m']:.4f} m",
            f"  quasi-static index {r['quasi_static_index']:.3g}; largest axial force "
            f"{r['max_tendon_force_N']['max_N']:.1f} N (actuator {r['max_tendon_force_N']['actuator']}); "
            f"min clearance {clearance}",
            f"  simulated {r['sim_time_s']:.1f} s in {r['wall_time_s']:.1f} s wall -> {out}",
        ]
    )


def simulate_run_folder(run: Path, *, quiet: bool = False) -> int:
    """Replay ``run/trajectory.npz`` with the default options into ``run/simulate``; 0 follows, 1 not."""
    from ..sim import SimulateOptions, simulate
    from ..trajectory import load_trajectory

    path = Path(run) / "trajectory.npz"
    result = simulate(load_trajectory(path), Path(run) / "simulate", SimulateOptions(), where=str(path))
    if not quiet:
        print(format_physics(result, Path(run) / "simulate"))
    return 0 if result["verdict"] == "follows" else 1
