"""The figures of a run folder: the one place the run driver's tasks import figure code from.

Locomotion: Fig. 3 snapshots, Fig. 4 centre-of-mass path, Fig. 5 constraint history.
Morphing: Fig. 7 snapshots, energy and distances per iteration. Consumers of a finished
trajectory, called by :mod:`larkit.rundir` when a run closes and by :meth:`larkit.Run.save`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["locomotion_figures", "morph_figures"]


def locomotion_figures(traj: Any, run: dict[str, Any], out: Path, files: dict[str, str]) -> None:
    """Fig. 4, 5 and 3 of a locomotion run into ``out`` (file names from ``files``)."""
    from .figures import plot_com_paths, plot_constraint_history, plot_snapshots

    polyline = np.vstack([np.asarray(run["path"]["start"])[None, :], np.asarray(run["path"]["waypoints"])])
    label = run["options"]["cost"] + ("" if run["options"]["recovery"] else " (no recovery)")
    plot_com_paths({label: traj}, polyline, out / files["com_path"])
    plot_constraint_history(traj, out / files["constraints"])
    plot_snapshots(traj, out / files["snapshots"], n=6)


def morph_figures(traj: Any, out: Path, files: dict[str, str]) -> None:
    """Fig. 7 snapshots and the energy / distance history of a morph into ``out``."""
    from .figures import plot_morph_history, plot_snapshots

    x = traj.extra
    history = {k: np.asarray(x[k]) for k in ("iteration", "energy", "chamfer", "hausdorff") if k in x}
    plot_snapshots(traj, out / files["snapshots"], n=6)
    plot_morph_history(history, out / files["history"])
