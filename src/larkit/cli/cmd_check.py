"""``larkit check TRAJECTORY [--json]``: is every frame of a run feasible?"""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check",
        help="check every constraint over every frame of a trajectory (.npz)",
        description=(
            "Check lengths, clearance, ground, joint angles and rate limits over every frame of a trajectory. "
            "Exit status: 0 feasible, 1 a constraint violated beyond the tolerance, 2 a bad file or option."
        ),
    )
    p.add_argument("trajectory", help="a trajectory .npz written by larkit")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "--atol", type=float, default=None, help="tolerance on g (m, rad, m/s); default TOL.feasibility_atol (1e-6)"
    )
    p.set_defaults(func=run_check)


def run_check(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..check import check_trajectory
    from ..errors import InputError
    from ..tolerances import TOL
    from ..trajectory import load_trajectory

    atol = TOL.feasibility_atol if args.atol is None else args.atol
    if not (atol >= 0 and atol < float("inf")):
        raise InputError(f"--atol: must be a finite number >= 0, got {args.atol}")
    report = replace(check_trajectory(load_trajectory(args.trajectory), atol), source=args.trajectory)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.format_table())
    return 0 if report.ok else 1
