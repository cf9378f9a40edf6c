"""``larkit render TRAJECTORY --to OUT``: snapshot grid, animation or interactive viewer."""

from __future__ import annotations

import argparse


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of frames per second, got {text!r}") from None
    if not 0 < value <= 120:
        raise argparse.ArgumentTypeError(f"expected a frame rate in (0, 120], got {value:g}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render",
        help="render a trajectory to .png (snapshots), .gif/.mp4 (animation) or .html (interactive viewer)",
        description=(
            "Render a trajectory; the suffix of --to picks the output: .png a grid of snapshots, "
            ".gif or .mp4 an animation (MP4 needs ffmpeg on PATH), .html a self-contained 3D viewer "
            "that works offline (drag to rotate, wheel to zoom, time slider, play/pause)."
        ),
    )
    p.add_argument("trajectory", help="a trajectory .npz written by larkit")
    p.add_argument("--to", required=True, metavar="OUT", help="output file: .png, .gif, .mp4 or .html")
    p.add_argument("--color", choices=("length", "rate"), default="length", help="colour actuators by length or rate")
    p.add_argument("--fps", type=_fps, default=None, help="frames per second of an animation or playback (default 20)")
    p.add_argument(
        "--max-frames",
        type=_positive_int,
        default=None,
        metavar="N",
        help="at most N evenly spaced frames (.png: number of snapshots); defaults 6 png, 200 gif, 400 mp4, 2000 html",
    )
    p.set_defaults(func=run_render)


def run_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import InputError
    from ..outputs import RENDER_SUFFIXES, render
    from ..trajectory import load_trajectory

    out = Path(args.to)
    if out.suffix.lower() not in RENDER_SUFFIXES:  # before loading: a typo should not cost a load
        raise InputError(f"{out}: unknown render suffix '{out.suffix}'; use one of {', '.join(RENDER_SUFFIXES)}")
    traj = load_trajectory(args.trajectory)
    path = render(traj, out, color=args.color, fps=args.fps, max_frames=args.max_frames)
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0
