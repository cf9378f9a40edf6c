"""A morph's inputs, from the CLI's words or from Python objects, checked before anything runs.

:func:`prepare` turns the keyword arguments of :func:`larkit.morph` (each one a CLI
option) into a :class:`Setup`: the options, the target placed next to the robot, the
outer mesh and the :class:`~larkit.morphing.morph.Morpher`. :func:`frames` is the loop
as a generator.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..frames import Frame, Stop
from ..model import Robot
from .morph import Morpher, MorphOptions, iterate
from .outer_mesh import outer_mesh
from .placement import align_target
from .targets import DEFAULT_TARGET_POINTS, load_target, place_target

__all__ = ["DESCENTS", "PLACEMENTS", "Setup", "frames", "prepare", "prepare_target"]

PLACEMENTS = ("paper", "aligned")
DESCENTS = ("gradient", "scaled")


def prepare_target(
    robot: Robot,
    spec: str | np.ndarray,
    faces: np.ndarray,
    *,
    placement: str = "paper",
    scale: float | None = None,
    n_points: int = DEFAULT_TARGET_POINTS,
    seed: int = 0,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Load and place a target next to the robot.

    ``"paper"``: :func:`~larkit.morphing.targets.place_target` (bounding diagonal equal to
    the robot's times ``scale``, centred over the robot, resting on the ground).
    ``"aligned"``: that, then the upright similarity ICP of
    :func:`~larkit.morphing.placement.align_target`, which also fits the size unless
    ``scale`` is given. ``spec`` is a target name, a file, or a point cloud ``(k, 3)``.

    Returns
    -------
    points : ndarray, shape (k, 3)
    info : dict
        How the target was made (for ``run.json`` and the summary).
    """
    if placement not in PLACEMENTS:
        raise InputError(f"--placement {placement!r}: expected one of {', '.join(PLACEMENTS)}")
    if isinstance(spec, str):
        raw, name = load_target(spec, n_points=n_points, seed=seed), str(spec)
    else:
        raw, name = np.asarray(spec, dtype=np.float64), "points"
        if raw.ndim != 2 or raw.shape[1] != 3 or len(raw) < 4 or not np.all(np.isfinite(raw)):
            raise InputError(f"target: a point cloud must be a finite (k, 3) array with k >= 4, got {raw.shape}")
    q = place_target(raw, robot.positions, scale=1.0 if scale is None else scale)
    info: dict[str, Any] = {"spec": name, "n_points": len(q), "seed": seed, "placement": placement, "scale": scale}
    if placement == "aligned":
        q, sim = align_target(q, robot.positions, faces, fix_scale=None if scale is None else 1.0)
        info["similarity"] = {"scale": sim.scale, "yaw_rad": sim.yaw, "translation": sim.translation.tolist()}
    return q, info


@dataclass
class Setup:
    """A checked morph, ready to start: nothing has run and nothing is written."""

    robot: Robot
    options: MorphOptions
    target: np.ndarray
    faces: np.ndarray
    info: dict[str, Any]
    morpher: Morpher


def prepare(
    robot: Robot | str,
    *,
    target: str | np.ndarray,
    placement: str = "paper",
    scale: float | None = None,
    points: int = DEFAULT_TARGET_POINTS,
    seed: int = 0,
    descent: str = "gradient",
    **options: Any,
) -> Setup:
    """Check every input of a morph and place its target (see :func:`larkit.morph`).

    ``options`` are :class:`~larkit.morphing.morph.MorphOptions` fields (``iterations``,
    ``dt``, ``kappa``, ``kappa_final``, ...); ``descent="scaled"`` sets ``scaled``. The
    sound defaults (:mod:`larkit.guards`): ``min_sigma`` absent is ``TOL.sound_sigma``, 0
    or None off; ``force_limits`` absent or None is on exactly for a robot with force
    parameters.

    Raises
    ------
    InputError
        A bad option or target; an infeasible or uncontrollable start.
    """
    from ..guards import DEFAULT_MIN_SIGMA, resolve_force_limits, resolve_min_sigma
    from ..locomotion.setup import as_robot
    from ..preflight import require_controllable, require_feasible_start
    from .morph import MorphOptions

    robot = as_robot(robot)
    if descent not in DESCENTS:
        raise InputError(f"--descent {descent!r}: expected one of {', '.join(DESCENTS)}")
    names = set(MorphOptions.__dataclass_fields__) - {"scaled"}
    unknown = sorted(set(options) - names)
    if unknown:
        raise InputError(f"{unknown[0]}: not an option of a morph (options: {', '.join(sorted(names))})")
    options = {
        **options,
        "min_sigma": resolve_min_sigma(options.get("min_sigma", DEFAULT_MIN_SIGMA), "--min-sigma"),
        "force_limits": resolve_force_limits(options.get("force_limits"), robot),
    }
    opts = MorphOptions(**{k: v for k, v in options.items() if v is not None}, scaled=descent == "scaled").check()
    if not isinstance(points, int) or isinstance(points, bool) or points < 4:
        raise InputError(f"--points: must be at least 4, got {points}")
    if scale is not None and not (isinstance(scale, (int, float)) and 0 < scale < 1e6 and math.isfinite(scale)):
        raise InputError(f"--scale: must be a positive number, got {scale}")
    require_controllable(robot)
    require_feasible_start(robot)
    mesh = outer_mesh(robot.positions)
    q, info = prepare_target(robot, target, mesh.faces, placement=placement, scale=scale, n_points=points, seed=seed)
    return Setup(robot, opts, q, mesh.faces, info, Morpher(robot, q, mesh.faces, opts))


def start_frame(morpher: Morpher) -> Frame:
    """Frame 0: the robot's own positions with their energy and distances."""
    positions = morpher.robot.positions
    return Frame(0.0, positions, records=morpher.record(morpher.evaluate(positions, 0), 0))


def frames(robot: Robot | str, **options: Any) -> Generator[Frame, None, Stop]:
    """The morph loop as a generator: the start frame, then one frame per iteration.

    Takes the keyword arguments of :func:`larkit.morph` that describe the run (not
    ``out``, ``progress``, ``check`` or ``figures``); returns (``StopIteration.value``)
    the :class:`~larkit.frames.Stop`. Nothing is written, drawn or printed.
    """
    setup = prepare(robot, **options)
    first = start_frame(setup.morpher)
    yield first
    energies = [float(first.records["energy"])]
    return (yield from iterate(setup.morpher, first.positions.copy(), 0.0, 0, energies))
