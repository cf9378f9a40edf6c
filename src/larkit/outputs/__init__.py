"""The outputs: everything that reads a trajectory and draws or writes it, never drives a task.

- :mod:`.view`: the trajectory reader of the outputs (:func:`~.view.view`, checked once,
  derived quantities filled in) and the per-frame clearance;
- :mod:`.figures`: the paper's figures (matplotlib, Agg);
- :mod:`.animation`: GIF and MP4; :mod:`.html`: the self-contained viewer, whose page,
  script and style are the package data in ``outputs/viewer/``;
- :mod:`.export`: hardware commands (CSV, JSON);
- :func:`render` (here): a trajectory to a file whose suffix picks the output.

``render(traj, out)``: ``.png`` a grid of snapshots (:func:`larkit.outputs.figures.plot_snapshots`),
``.gif`` / ``.mp4`` an animation (:mod:`larkit.outputs.animation`), ``.html`` a
self-contained interactive 3D viewer (:mod:`larkit.outputs.html`). Heavy imports happen
inside the functions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = ["DEFAULT_MAX_FRAMES", "RENDER_SUFFIXES", "render"]

RENDER_SUFFIXES = (".png", ".gif", ".mp4", ".html")
#: Frames kept when ``max_frames`` is not given: snapshots in a grid, animation frames
#: (a 10 s clip at the default 20 fps), viewer frames (the data stays a few MB).
DEFAULT_MAX_FRAMES = {".png": 6, ".gif": 200, ".mp4": 400, ".html": 2000}
DEFAULT_FPS = 20.0
#: Numbers the viewer page embeds at most when ``max_frames`` is not given.
HTML_NUMBER_BUDGET = 3_000_000


def render(
    traj: Any,
    out: str | Path,
    *,
    color: str = "length",
    fps: float | None = None,
    max_frames: int | None = None,
) -> Path:
    """Render ``traj`` to ``out``; the suffix picks the output.

    Parameters
    ----------
    traj : Trajectory or mapping
        Any object with the keys of the trajectory format.
    out : str or Path
        ``.png`` (snapshot grid), ``.gif`` or ``.mp4`` (animation; MP4 needs ``ffmpeg``
        on PATH), ``.html`` (interactive viewer, works offline).
    color : {"length", "rate"}
        What colours the actuators.
    fps : float, optional
        Frames per second of an animation or of the viewer's playback (default 20).
    max_frames : int, optional
        At most this many frames, evenly spaced, first and last kept (for ``.png`` the
        number of snapshots); defaults in :data:`DEFAULT_MAX_FRAMES`, and for ``.html``
        also no more than keeps the page under :data:`HTML_NUMBER_BUDGET` numbers.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Unknown suffix, bad option, malformed trajectory, ``.mp4`` without ffmpeg.
    larkit.outputs.animation.RenderError
        ffmpeg failed.
    """
    from ._style import colour_values
    from .view import view

    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in RENDER_SUFFIXES:
        raise InputError(f"{path}: unknown render suffix '{path.suffix}'; use one of {', '.join(RENDER_SUFFIXES)}")
    tv = None
    if max_frames is None:
        max_frames = DEFAULT_MAX_FRAMES[suffix]
        if suffix == ".html":
            # Keep the page to ~3e6 embedded numbers (~25 MB) however large the robot.
            tv = view(traj)
            per_frame = 3 * tv.positions.shape[1] + 2 * tv.n_edges + 3
            max_frames = int(min(max_frames, max(2, HTML_NUMBER_BUDGET // per_frame)))
    if isinstance(max_frames, bool) or int(max_frames) != max_frames or max_frames < 1:
        raise InputError(f"--max-frames: expected a positive integer, got {max_frames!r}")
    fps = DEFAULT_FPS if fps is None else float(fps)
    if suffix == ".mp4":
        from .animation import require_ffmpeg

        require_ffmpeg()  # before any work, so the error comes at once
    tv = view(traj) if tv is None else tv
    colour_values(tv, color)  # checks the colour mode
    if suffix == ".png":
        from .figures import plot_snapshots

        return plot_snapshots(tv, path, n=int(max_frames), color=color)
    if suffix == ".html":
        from .html import write_html

        return write_html(tv, path, color=color, fps=fps, max_frames=int(max_frames))
    from .animation import write_gif, write_mp4

    writer = write_gif if suffix == ".gif" else write_mp4
    return writer(tv, path, color=color, fps=fps, max_frames=int(max_frames))
