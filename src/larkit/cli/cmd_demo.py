"""``larkit demo``: the paper's experiments on the built-in robot, with a report."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the paper's experiments on pyramid34 and write a report")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--quick", action="store_true", help="a reduced run (few steps and iterations), for a smoke test")
    p.add_argument("--jobs", type=int, default=2, help="experiments run at once (default 2, one per core)")
    p.add_argument("--no-render", action="store_true", help="skip the animations and HTML viewers")
    p.add_argument(
        "--resume", action="store_true", help="reuse the finished experiments in --out and resume the interrupted ones"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..demo import DemoSettings, run_demo
    from ..errors import InputError

    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    results = run_demo(
        DemoSettings(
            out=Path(args.out), quick=args.quick, jobs=args.jobs, render=not args.no_render, resume=args.resume
        )
    )
    failed = [r["key"] for r in results["experiments"] if r.get("error")]
    return 1 if failed else 0
