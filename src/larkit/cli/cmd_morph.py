"""``larkit morph ROBOT --target cube|l-shape|FILE``: shape morphing (paper section V, Fig. 7).

Exit status: 0 the morph ended (converged or at its iteration limit) and its trajectory
passed the independent check; 1 it stopped without a feasible step or failed the check;
2 bad input; 130 interrupted (the trajectory and a summary marked incomplete are saved:
``--resume DIR`` continues to the same result as an uninterrupted run). A thin layer over
:func:`larkit.morph` and :func:`larkit.resume`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..tolerances import TOL

#: Run options given on the command line (None in argparse, so --resume can tell).
_RUN_OPTIONS = (
    "min_sigma",
    "target",
    "placement",
    "scale",
    "iterations",
    "dt",
    "kappa",
    "kappa_final",
    "descent",
    "points",
    "seed",
    "force_limits",
    "mu",
    "contact_model",
    "out",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "morph",
        help="morph a robot's outer surface to a target shape (Fig. 7)",
        description="Shape morphing (paper section V): the Hoppe-style energy (eq. 18-22) descended through "
        "Algorithm 1 with the tracking objective (eq. 23). Writes DIR/trajectory.npz (with target_points and "
        "faces), DIR/summary.json, DIR/run.json and the figures as it goes.",
    )
    p.add_argument("robot", nargs="?", help="a built-in robot name or a robot JSON file (not with --resume)")
    p.add_argument(
        "--target",
        help="required unless --resume: cube | l-shape | a point cloud (.npy .xyz .txt .csv .ply) or a mesh "
        "(.stl .obj .ply .off), sampled uniformly",
    )
    p.add_argument(
        "--placement",
        choices=("paper", "aligned"),
        help="paper: centred over the robot, on the ground, bounding size of the robot (default); "
        "aligned: then an upright similarity ICP onto the robot (pose and size)",
    )
    p.add_argument("--scale", type=float, help="size factor on the default size (aligned: fixes the size)")
    p.add_argument("--iterations", type=int, help="iteration limit (default 300)")
    p.add_argument("--dt", type=float, help="time step of Algorithm 1, s (default 0.1)")
    p.add_argument("--kappa", type=float, help="spring weight of eq. 20 (default 0.05)")
    p.add_argument("--kappa-final", type=float, help="anneal kappa geometrically to this over 100 iterations")
    p.add_argument(
        "--descent",
        choices=("gradient", "scaled"),
        help="gradient: the paper's -grad E with one safe step size (default); scaled: each vertex's gradient "
        "scaled by its own Gershgorin bound (converges faster, reaches sparsely covered corners)",
    )
    p.add_argument("--points", type=int, help="points sampled from a mesh target (default 2000)")
    p.add_argument("--seed", type=int, help="seed of the surface sampling (default 0)")
    p.add_argument(
        "--min-sigma",
        type=float,
        metavar="S",
        help="sound guard: keep the robot's own rigidity (R's (3n-6)-th singular value) at or above S at every "
        f"frame (default {TOL.sound_sigma:g}, docs/soundness.md); 0: off, the paper's morph",
    )
    from .cmd_locomote import add_force_options

    add_force_options(p)
    p.add_argument("--out", metavar="DIR", help="run directory (default morph-ROBOT-TARGET)")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run saved in DIR")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no report on stdout")
    p.set_defaults(func=run_morph_cmd)


def run_morph_cmd(args: argparse.Namespace) -> int:
    from ..api import morph, resume

    progress = not args.quiet
    if args.resume:
        given = [n for n in _RUN_OPTIONS if getattr(args, n) is not None]
        if args.robot or given:
            what = "ROBOT" if args.robot else "--" + given[0].replace("_", "-")
            raise InputError(f"--resume: {what} cannot be given; the run's own settings (DIR/run.json) are used")
        run = resume(args.resume, kind="morph", progress=progress, figures=not args.no_figures)
    else:
        if not args.robot:
            raise InputError("ROBOT: give a built-in robot name or a robot file (or --resume DIR)")
        if not args.target:
            raise InputError("--target: give cube, l-shape or a point-cloud / mesh file")
        from ..locomotion.setup import as_robot

        robot = as_robot(args.robot)
        kw: dict[str, Any] = {k: getattr(args, k) for k in _RUN_OPTIONS if getattr(args, k) is not None}
        kw.pop("out", None)
        if kw.get("min_sigma") == 0:  # --min-sigma 0: the guard off, the paper's morph
            kw["min_sigma"] = None
        name = Path(args.target).stem if Path(args.target).suffix else args.target
        out = Path(args.out or f"morph-{robot.name}-{name}")
        run = morph(robot, **kw, out=out, progress=progress, figures=not args.no_figures)
    assert run.out is not None
    if not args.quiet:
        print(format_summary(run.summary, run.out))
    return 0 if run.ok else 1


def format_summary(s: dict[str, Any], out: Path) -> str:
    """A few lines for the terminal."""
    head = "converged" if s["converged"] else f"stopped: {s['stop_reason']}"
    viol = s["max_constraint_violation"]
    lines = [
        f"{s['robot']} -> {s['target']} ({s['placement']} placement, {s['n_target_points']} points): {head} "
        f"after {s['iterations']} iterations",
        f"  Chamfer {s['chamfer_initial']:.4f} -> {s['chamfer_distance']:.4f} m, Hausdorff "
        f"{s['hausdorff_initial']:.4f} -> {s['hausdorff_distance']:.4f} m, energy {s['energy_initial']:.4g} -> "
        f"{s['energy_final']:.4g}",
        f"  largest constraint violation {'n/a' if viol is None else format(viol, '.3g')}, wall time "
        f"{s['wall_time_s']:.1f} s -> {out}",
    ]
    if s["stop_reason"] == "infeasible":
        lines.append(f"  no feasible step at iteration {s['stop'].get('iteration')}: {s['stop'].get('why', '')}")
    return "\n".join(lines)
