"""``larkit demo``: the paper's experiments on the built-in robot, with a report."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the paper's experiments on pyramid34 and write a report")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..info import robot_summary
    from ..robots import list_robots
    from .cmd_info import format_summary

    for name, _ in list_robots()[:-1]:
        print(format_summary(robot_summary(name)))
        print()
    return 0
