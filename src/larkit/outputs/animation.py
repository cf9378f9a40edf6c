"""GIF and MP4 animations of a trajectory: actuators coloured by length or rate, ground, CoM path.

Frames are drawn with matplotlib on an Agg canvas and handed as RGB buffers to Pillow
(GIF) or to an ``ffmpeg`` process through a pipe (MP4, H.264), so no matplotlib
animation writer and no temporary frame files are involved.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, LarkitError
from ._style import colour_values, new_figure, pick_frames, scene_box, style_context
from .view import TrajectoryView

__all__ = ["RenderError", "animation_frames", "require_ffmpeg", "write_gif", "write_mp4"]


class RenderError(LarkitError):
    """An external tool (ffmpeg) failed while writing an output."""


#: Pixel size of animation frames (even, as H.264 with yuv420p needs).
FRAME_SIZE = (800, 600)


def require_ffmpeg() -> str:
    """Path of the ``ffmpeg`` executable; a one-line :class:`InputError` when it is not on PATH."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        raise InputError(
            "writing .mp4 needs ffmpeg, which is not on PATH: install it (apt-get install ffmpeg) or render to .gif"
        )
    return exe


def animation_frames(tv: TrajectoryView, frames: np.ndarray, *, color: str = "length") -> Iterator[np.ndarray]:
    """Yield one ``(H, W, 3)`` uint8 RGB image per index in ``frames``.

    The camera keeps one scale for the whole animation (the box that holds the robot at
    every frame) and follows the robot over the ground, so a long walk stays visible.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    from .figures import _nice_step, _title, draw_robot_3d

    _, lo, hi, cmap_name, label = colour_values(tv, color)
    norm, cmap = Normalize(lo, hi), colormaps[cmap_name]
    span = scene_box(tv, frames)
    w, h = FRAME_SIZE
    with style_context():
        fig = new_figure((w / 100, h / 100))
        fig.set_dpi(100)
        ax = fig.add_axes((0.0, 0.02, 0.84, 0.9), projection="3d")
        cax = fig.add_axes((0.86, 0.2, 0.025, 0.6))
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, label=label)
        title = _title(tv)
        header = fig.text(0.02, 0.96, "", fontsize=10, family="monospace")
        grid = _nice_step(span / 6)
        for k in frames:
            ax.cla()
            draw_robot_3d(ax, tv, int(k), span=span, color=color, norm=norm, cmap=cmap)
            # No tick labels in a moving view (they cost most of the drawing time and jump
            # as the camera follows); the ground grid spacing gives the scale instead.
            ax.set_axis_off()
            ax.set_box_aspect((1, 1, 1), zoom=1.2)  # without tick labels the cube can fill the frame
            ax.view_init(elev=22, azim=-60)
            header.set_text(
                f"{title + '   ' if title else ''}t = {tv.time[k]:8.3f} s   frame {int(k)}/{tv.n_frames - 1}"
                f"   ground grid {grid:g} m"
            )
            fig.canvas.draw()
            rgba = np.asarray(fig.canvas.buffer_rgba())
            yield np.ascontiguousarray(rgba[..., :3])


def _check_fps(fps: float) -> float:
    if not (np.isfinite(fps) and 0 < fps <= 120):
        raise InputError(f"--fps: expected a frame rate in (0, 120], got {fps}")
    return float(fps)


def write_gif(tv: TrajectoryView, out: Path, *, color: str, fps: float, max_frames: int) -> Path:
    """Write an animated GIF of at most ``max_frames`` evenly spaced frames at ``fps``."""
    from PIL import Image

    fps = _check_fps(fps)
    frames = pick_frames(tv.n_frames, max_frames)
    images = [
        Image.fromarray(rgb).quantize(colors=255, method=Image.Quantize.FASTOCTREE)
        for rgb in animation_frames(tv, frames, color=color)
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    # GIF delays are whole centiseconds; every frame differs (the time label), so Pillow keeps them all.
    images[0].save(
        out, save_all=True, append_images=images[1:], duration=max(20, round(1000 / fps)), loop=0, optimize=False
    )
    return out


def write_mp4(tv: TrajectoryView, out: Path, *, color: str, fps: float, max_frames: int) -> Path:
    """Write an H.264 MP4 through ffmpeg (checked for first, before any frame is drawn)."""
    exe = require_ffmpeg()
    fps = _check_fps(fps)
    frames = pick_frames(tv.n_frames, max_frames)
    out.parent.mkdir(parents=True, exist_ok=True)
    w, h = FRAME_SIZE
    cmd = [
        exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}",
        "-i", "-", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", str(out),
    ]  # fmt: skip
    proc: Any = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for rgb in animation_frames(tv, frames, color=color):
            if rgb.shape[:2] != (h, w):
                raise RenderError(f"internal: frame of {rgb.shape[1]}x{rgb.shape[0]} px, expected {w}x{h}")
            proc.stdin.write(rgb.tobytes())
        proc.stdin.close()
    except BrokenPipeError:
        pass  # ffmpeg died: its message is read below
    except BaseException:
        proc.kill()
        proc.wait()
        out.unlink(missing_ok=True)
        raise
    err = proc.stderr.read().decode(errors="replace").strip()
    if proc.wait() != 0:
        out.unlink(missing_ok=True)
        last = err.splitlines()[-1] if err else f"exit status {proc.returncode}"
        raise RenderError(f"ffmpeg failed writing {out}: {last}")
    return out
