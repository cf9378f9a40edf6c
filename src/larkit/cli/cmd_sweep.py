"""``larkit sweep SPEC``: a parameter study on Dask, one tidy table of results.

Exit status: 0 every run ended (``ok`` or ``stopped``); 1 some run failed twice (recorded
in the table); 2 bad input (the spec, an option, an unreachable scheduler); 130
interrupted (the table holds every finished run: ``--resume``).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a parameter study (a TOML spec) on Dask: a local cluster or a running scheduler",
        description="Runs every combination of a TOML spec's [grid] (and its [[case]] tables) as larkit runs on "
        "Dask distributed; writes DIR/results.parquet and DIR/results.csv (one row per run) as results come in, "
        "each run's folder under DIR/runs/, and figures of the main metrics. See docs/sweeps.md.",
    )
    p.add_argument("spec", metavar="SPEC", help="the sweep spec, a TOML file")
    p.add_argument("--out", metavar="DIR", help="output folder (default sweep-<SPEC name>)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="local cluster of N worker processes (default 1)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--resume", action="store_true", help="skip the runs DIR already finished, run the others")
    p.add_argument("--summaries-only", action="store_true", help="keep only the table, not each run's folder")
    p.add_argument("--no-figures", action="store_true", help="skip the figures of the metrics")
    p.add_argument("--quiet", action="store_true", help="no progress on stdout/stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..sweep import SweepSettings, run_sweep

    spec = Path(args.spec)
    settings = SweepSettings(
        spec=spec,
        out=Path(args.out or f"sweep-{spec.stem}"),
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        summaries_only=args.summaries_only,
        progress=not args.quiet,
        figures=not args.no_figures,
    )
    result = run_sweep(settings, say=(lambda _m: None) if args.quiet else print)
    return 1 if result["counts"]["failed"] else 0
