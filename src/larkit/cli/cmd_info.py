"""``larkit info ROBOT`` and ``larkit list``."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="rigidity and controllability analysis of a robot")
    p.add_argument("robot", help="a built-in robot name (see `larkit list`) or a robot JSON file")
    p.add_argument("--json", action="store_true", help="print the analysis as JSON")
    p.set_defaults(func=run_info)
    q = sub.add_parser("list", help="list the built-in robots")
    q.set_defaults(func=run_list)


def run_info(args: argparse.Namespace) -> int:
    from ..info import robot_summary

    summary = robot_summary(args.robot)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return 0


def format_summary(s: dict) -> str:
    yes = {True: "yes", False: "no"}
    lines = [
        f"{s['name']}: {s['n_vertices']} vertices, {s['n_edges']} actuators",
        f"  actuator limits      {s['min_length']:g} to {s['max_length']:g} m, diameter {s['diameter']:g} m"
        + (f", rate limit {s['rate_limit']:g} m/s" if s.get("rate_limit") else ""),
        f"  rank of R            {s['rank']} (infinitesimally rigid needs {s['required_rank']})",
        f"  infinitesimally rigid {yes[s['infinitesimally_rigid']]}",
        f"  minimally rigid      {yes[s['minimally_rigid']]}",
        f"  generically rigid    {yes[s['generically_rigid']]}",
        f"  flexes               {s['n_flexes']}",
        f"  self-stresses        {s['n_self_stresses']} (redundant actuators that must be coordinated)",
        f"  controllable (Prop. 2) {yes[s['controllable']]}",
    ]
    if s.get("sigma_min") is not None:
        lines.append(f"  smallest singular value of R {s['sigma_min']:.4g}")
    if "ground_contacts" in s:
        c = s["ground_contacts"]
        lines.append(
            f"  on the ground: {c['n_vertices']} vertices held; rigid motion removed {yes[c['holds_rigid_motion']]},"
            f" {c['n_coordinated']} rates coordinated (eq. 10)"
        )
    lines.append(
        f"  feasible start       {yes[s['feasible_start']]}"
        + (f" ({s['infeasible_reason']})" if s.get("infeasible_reason") else "")
    )
    return "\n".join(lines)


def run_list(args: argparse.Namespace) -> int:
    from ..robots import list_robots

    for name, desc in list_robots():
        print(f"{name:<18} {desc}")
    return 0
