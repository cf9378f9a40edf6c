"""One look for every figure, animation and the viewer: style, colours, camera box.

Matplotlib is imported inside the functions so that ``import larkit`` stays light.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .view import TrajectoryView

__all__ = [
    "ACTUATOR_COLOR",
    "FIGURE_SUFFIXES",
    "LIMIT_STYLE",
    "RC",
    "colour_values",
    "new_figure",
    "save_figure",
    "scene_box",
]

#: Matplotlib settings shared by every figure.
RC: dict[str, Any] = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.4,
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
    "figure.facecolor": "white",
}

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
ACTUATOR_COLOR = "#1f4e79"
#: Limits are dashed lines in every plot.
LIMIT_STYLE: dict[str, Any] = {"linestyle": "--", "linewidth": 1.0, "color": "#b22222"}
_RATE_CMAP = "berlin"  # matplotlib >= 3.10
PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#17becf", "#8c564b", "#e377c2", "#7f7f7f"]


def _rc() -> Any:
    from cycler import cycler

    rc = dict(RC)
    rc["axes.prop_cycle"] = cycler(color=PALETTE)
    return rc


def new_figure(figsize: tuple[float, float]) -> Any:
    """A matplotlib ``Figure`` on the Agg canvas, independent of pyplot's global state.

    Build its axes inside :func:`style_context` so they take the house style.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def check_figure_path(out: str | Path) -> Path:
    """The output path of a figure, its suffix checked; parent folders are created."""
    path = Path(out)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise InputError(f"{path}: unknown figure suffix '{path.suffix}'; use one of {', '.join(FIGURE_SUFFIXES)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def save_figure(fig: Any, out: str | Path) -> Path:
    """Write ``fig`` to ``out`` (PNG, SVG or PDF from the suffix) and return the path."""
    import matplotlib

    path = check_figure_path(out)
    with matplotlib.rc_context(_rc()):
        fig.savefig(path, format=path.suffix.lower()[1:], metadata=_metadata(path))
    return path


def _metadata(path: Path) -> dict[str, Any]:
    # No creation date in SVG/PDF so that the same trajectory gives the same file.
    if path.suffix.lower() == ".svg":
        return {"Date": None}
    if path.suffix.lower() == ".pdf":
        return {"CreationDate": None}
    return {}


def style_context() -> Any:
    """``with style_context():`` applies :data:`RC` while axes are built."""
    import matplotlib

    return matplotlib.rc_context(_rc())


def colour_values(tv: TrajectoryView, mode: str) -> tuple[np.ndarray, float, float, str, str]:
    """What colours the actuators: values ``(T, m)``, range, colormap name, colour-bar label.

    ``mode`` is ``"length"`` (range ``[min_length, max_length]``, viridis) or ``"rate"``
    (symmetric range ``±rate_limit``, or ``±max |L_dot|`` when unlimited, berlin).
    """
    if mode == "length":
        return tv.lengths, tv.min_length, tv.max_length, "viridis", "actuator length L (m)"
    if mode == "rate":
        top = tv.rate_limit if tv.rate_limit is not None else float(np.max(np.abs(tv.length_rates)))
        top = top if top > 0 else 1.0
        # A dark-centred diverging map, so actuators at rest stay visible on a light background.
        return tv.length_rates, -top, top, _RATE_CMAP, "actuator rate dL/dt (m/s)"
    raise InputError(f"--color: expected 'length' or 'rate', got {mode!r}")


def scene_box(tv: TrajectoryView, frames: np.ndarray) -> float:
    """Edge of the cube (m) that holds the robot at every frame in ``frames`` (and a morph target)."""
    pos = tv.positions[frames]
    span = float(np.max(pos.max(axis=1) - pos.min(axis=1)))
    if tv.target_points is not None and len(tv.target_points):
        span = max(span, float(np.max(np.ptp(tv.target_points, axis=0))))
    return 1.15 * max(span, 1e-6)


def frame_centre(tv: TrajectoryView, k: int, span: float) -> np.ndarray:
    """Where the camera looks at frame ``k``: over the robot's middle, ground at the bottom."""
    pos = tv.positions[k]
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    if tv.target_points is not None and len(tv.target_points):
        lo = np.minimum(lo, tv.target_points.min(axis=0))
        hi = np.maximum(hi, tv.target_points.max(axis=0))
    c = 0.5 * (lo + hi)
    c[2] = max(0.5 * span + min(lo[2], 0.0), c[2])
    return c


def pick_frames(n_frames: int, count: int) -> np.ndarray:
    """``count`` frame indices spread evenly over ``n_frames``, first and last included."""
    if count < 1:
        raise InputError(f"number of frames must be >= 1, got {count}")
    if count >= n_frames:
        return np.arange(n_frames)
    return np.unique(np.round(np.linspace(0, n_frames - 1, count)).astype(np.int64))
