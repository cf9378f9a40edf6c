"""``larkit export TRAJECTORY --to commands.csv|commands.json``: actuator commands for hardware."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="write each actuator's length and rate at every time step (.csv or .json) and check the limits",
        description=(
            "Write, for every actuator in the robot file's edge order, its length (m) and rate (m/s) at every "
            "time step, with the time column, as CSV (time, L_0.., Ldot_0..) or JSON. Every length is checked "
            "against [min_length, max_length] and every rate against rate_limit. Exit status: 0 all within "
            "limits, 1 some are not (listed; the file is still written), 2 a bad file or option."
        ),
    )
    p.add_argument("trajectory", help="a trajectory .npz written by larkit")
    p.add_argument("--to", required=True, metavar="OUT", help="output file: .csv or .json")
    p.set_defaults(func=run_export)


def run_export(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import InputError
    from ..outputs.export import COMMAND_SUFFIXES, describe_violations, export_commands
    from ..trajectory import load_trajectory

    out = Path(args.to)
    if out.suffix.lower() not in COMMAND_SUFFIXES:
        raise InputError(f"{out}: unknown command file suffix '{out.suffix}'; use .csv or .json")
    table = export_commands(load_trajectory(args.trajectory), out)
    print(f"wrote {out}: {table.n_actuators} actuators x {table.n_frames} time steps")
    if table.ok:
        print(
            "every length is within [min_length, max_length]"
            + (" and every rate within rate_limit" if table.rate_limit else " (no rate limit recorded)")
        )
        return 0
    print(describe_violations(table))
    return 1
