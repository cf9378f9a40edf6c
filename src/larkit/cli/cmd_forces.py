"""``larkit forces TRAJ``: actuator forces, contact reactions and friction on every frame."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "forces",
        help="static forces of every frame of a trajectory: actuators, contacts, friction (docs/statics.md)",
        description=(
            "Solve the linear-elastic statics of every frame (contacts pinned, gravity -z) and compare the "
            "forces with the actuators' limits and the friction cone. Writes DIR/forces.npz, DIR/forces.json "
            "and DIR/forces.png. Exit status: 0 within every limit, 1 a limit broken (the frame and actuator "
            "are named), 2 a bad file or option, 130 interrupted (what was computed is saved)."
        ),
    )
    p.add_argument("trajectory", help="a trajectory .npz written by larkit")
    p.add_argument("--robot", help="a robot name or file giving masses and force parameters the trajectory lacks")
    p.add_argument("--mu", type=float, help="friction coefficient (default the trajectory's, else 0.5)")
    p.add_argument(
        "--contact-model",
        choices=("pinned", "unilateral"),
        default="pinned",
        help="pinned: contacts hold and may pull (default); unilateral: contacts that would pull lift off",
    )
    p.add_argument(
        "--carry",
        action="store_true",
        help="also ask per frame whether any self-stress carries the load within the limits and friction (SOCP)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default: beside the trajectory)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.set_defaults(func=run_forces)


def run_forces(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import InputError
    from ..runio import write_json_atomic
    from ..statics.history import force_history, force_summary
    from ..trajectory import load_trajectory

    if args.mu is not None and not (args.mu > 0 and args.mu < float("inf")):
        raise InputError(f"--mu: must be a positive number, got {args.mu}")
    traj = load_trajectory(args.trajectory)
    robot = None
    if args.robot:
        from ..robot_io import resolve_robot

        robot = resolve_robot(args.robot)  # its graph must match; its positions are not used
    out = Path(args.out) if args.out else Path(args.trajectory).resolve().parent
    out.mkdir(parents=True, exist_ok=True)
    hist = force_history(
        traj, robot, mu=args.mu, out=out / "forces.npz", contact_model=args.contact_model, carry=args.carry
    )
    summary = force_summary(hist)
    write_json_atomic(out / "forces.json", summary)
    if not args.no_figure and hist.frames:
        from ..statics.figure import plot_force_history

        plot_force_history(hist, traj.time, out / "forces.png")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return 0 if summary["ok"] else 1


def format_summary(s: dict) -> str:
    def num(x: object, fmt: str) -> str:
        return "n/a" if x is None else format(x, fmt)

    lines = [
        f"{s['frames']} frames, mu = {s['mu']:g}: {'within every limit' if s['ok'] else 'LIMIT BROKEN'}",
        f"  peak compression {num(s['max_compression_N'], '.4g')} N (ratio {num(s['max_compression_ratio'], '.3g')}), "
        f"peak tension {num(s['max_tension_N'], '.4g')} N (ratio {num(s['max_tension_ratio'], '.3g')})",
        f"  friction utilisation max {num(s['max_friction_utilisation'], '.3g')}, smallest normal force "
        f"{num(s['min_normal_force_N'], '.4g')} N, smallest sigma {num(s['min_sigma'], '.3g')}",
        f"  worst frame {s['worst_frame']}, actuator {s['worst_actuator']}",
    ]
    if "carriable_every_frame" in s:
        lines.append(
            f"  some self-stress carries the load within the limits on every frame: {s['carriable_every_frame']} "
            f"({s['frames_not_carriable']} frames not), best load ratio max {num(s['max_carry_ratio'], '.3g')}"
        )
    if s["violation"]:
        lines.append(f"  {s['violation']}")
    return "\n".join(lines)
