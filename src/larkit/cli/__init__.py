"""The ``larkit`` console script.

Each subcommand lives in a module ``larkit.cli.cmd_<name>`` exposing
``register(subparsers)``; the modules parse, call the library and report, and hold no
logic of their own. Heavy imports happen inside the command functions.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import pkgutil
import signal
import sys
from collections.abc import Sequence

from ..errors import LarkitError

__all__ = ["build_parser", "main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        # argparse's own errors also exit 2, but with the whole usage: keep one line.
        self.exit(2, f"larkit: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(prog="larkit", description="Kinematics, feasibility and control of Linear Actuator Robots.")
    parser.add_argument("--version", action="version", version=f"larkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    package = importlib.import_module(__name__)
    names = sorted(m.name for m in pkgutil.iter_modules(package.__path__) if m.name.startswith("cmd_"))
    for name in names:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit status.

    0: done (a locomotion run reached its last waypoint, a morph converged or ran its
    iterations, a check or export found everything within limits); 1: the task ended
    without completing (no feasible step, the step limit before the last waypoint) or a
    result failed its check; 2: bad input, with one line on stderr; 130: interrupted.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _dump_stacks_on_sigusr1()
    try:
        return int(args.func(args) or 0)
    except LarkitError as exc:
        print(f"larkit {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"larkit {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


def _dump_stacks_on_sigusr1() -> None:
    """``kill -USR1 PID`` prints every thread's stack to stderr (where a run is stuck).

    faulthandler writes to a file descriptor: a ``sys.stderr`` without one (the demo's tee
    of a sub-run's output) falls back to the process's own stderr, and to no hook at all.
    """
    if not hasattr(signal, "SIGUSR1"):
        return
    for stream in (sys.stderr, sys.__stderr__):
        try:
            faulthandler.register(signal.SIGUSR1, file=stream, all_threads=True)  # type: ignore[arg-type]
            return
        except (AttributeError, OSError, ValueError):  # no fileno(), or a closed or unsupported one
            continue


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
