"""The paper's figures 3-7 from trajectories, in one style.

Each function takes trajectories (any object with the keys of the trajectory format as
attributes or items, see ``docs/trajectory-format.md``), writes one file whose suffix
picks the format (``.png``, ``.svg`` or ``.pdf``) and returns its path. Limits are drawn
as dashed red lines wherever a quantity has one. Matplotlib is imported inside the
functions (Agg canvas, no pyplot), so ``import larkit`` stays light.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ._style import (
    ACTUATOR_COLOR,
    LIMIT_STYLE,
    check_figure_path,
    colour_values,
    frame_centre,
    new_figure,
    pick_frames,
    save_figure,
    scene_box,
    style_context,
)
from .view import TrajectoryView, min_clearance_history, view

__all__ = ["draw_robot_3d", "plot_com_paths", "plot_constraint_history", "plot_morph_history", "plot_snapshots"]


def draw_robot_3d(
    ax: Any,
    tv: TrajectoryView,
    k: int,
    *,
    span: float,
    color: str | None = "length",
    com_path: bool = True,
    norm: Any = None,
    cmap: Any = None,
) -> Any:
    """Draw frame ``k`` on a 3D axes: actuators, ground grid, a scene's obstacles, CoM path, morph target.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.Axes3D
    tv : TrajectoryView
    k : int
        Frame index.
    span : float
        Edge of the viewing cube (m), the same for every frame so sizes compare.
    color : {"length", "rate", None}
        What colours the actuators; ``None`` draws them in one colour.
    com_path : bool
        Draw the centre-of-mass path up to frame ``k`` projected on the ground.
    norm, cmap : matplotlib Normalize and Colormap, optional
        Used when ``color`` is set (see :func:`larkit.outputs._style.colour_values`).

    Returns
    -------
    mpl_toolkits.mplot3d.art3d.Line3DCollection
        The actuators, for a colour bar or an animation update.
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    pos = tv.positions[k]
    c = frame_centre(tv, k, span)
    h = span / 2
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_zlim(c[2] - h, c[2] + h)
    ax.set_box_aspect((1, 1, 1))
    ax.computed_zorder = False  # the ground is always behind the robot
    ax.set_xlabel("x (m)", labelpad=-6)
    ax.set_ylabel("y (m)", labelpad=-6)
    ax.set_zlabel("z (m)", labelpad=-6)
    ax.tick_params(labelsize=6, pad=-2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((1.0, 1.0, 1.0, 0.0))
    # The ground (z = 0, or the recorded terrain): a light grid at fixed world
    # coordinates, so motion shows against it.
    step = _nice_step(span / 6)
    lo_x, hi_x, lo_y, hi_y = c[0] - h, c[0] + h, c[1] - h, c[1] + h
    gx = np.arange(np.ceil(lo_x / step), np.floor(hi_x / step) + 1) * step
    gy = np.arange(np.ceil(lo_y / step), np.floor(hi_y / step) + 1) * step
    s = np.linspace(0.0, 1.0, 2 if tv.terrain is None else 41)  # samples along each grid line
    lines_x = [np.column_stack([np.full_like(s, x), lo_y + s * (hi_y - lo_y)]) for x in gx]
    lines_y = [np.column_stack([lo_x + s * (hi_x - lo_x), np.full_like(s, y)]) for y in gy]
    grid = [np.column_stack([xy, tv.ground_height(xy)]) for xy in lines_x + lines_y]
    if tv.terrain is None:
        if c[2] - h <= 0:
            plane = [[(lo_x, lo_y, 0), (hi_x, lo_y, 0), (hi_x, hi_y, 0), (lo_x, hi_y, 0)]]
            ax.add_collection3d(Poly3DCollection(plane, facecolors="#d9cfb8", edgecolors="none", alpha=0.45, zorder=0))
            ax.add_collection3d(Line3DCollection(grid, colors="#8a8170", linewidths=0.5, alpha=0.7, zorder=0))
    else:
        X, Y = np.meshgrid(np.linspace(lo_x, hi_x, 31), np.linspace(lo_y, hi_y, 31))
        Z = tv.ground_height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        ax.plot_surface(X, Y, Z, color="#d9cfb8", alpha=0.45, shade=False, linewidth=0, zorder=0)
        ax.add_collection3d(Line3DCollection(grid, colors="#8a8170", linewidths=0.5, alpha=0.7, zorder=0))
    _draw_obstacles(ax, tv, c - h, c + h)
    if com_path:
        path = tv.com[: k + 1, :2].copy()
        outside = np.any(np.abs(path - c[:2]) > h, axis=1)  # mplot3d does not clip lines to the box
        path[outside] = np.nan
        z = np.where(outside, np.nan, tv.ground_height(np.nan_to_num(path)))
        ax.plot(path[:, 0], path[:, 1], z, color="#e07b00", lw=1.2, label="CoM path", zorder=1)
    if tv.target_points is not None and len(tv.target_points):
        q = tv.target_points
        alpha = 0.35 * min(1.0, 500 / len(q)) ** 0.7  # a dense cloud must not hide the robot
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=2, color="#d62728", alpha=alpha, depthshade=False, zorder=1)
    segs = np.stack([pos[tv.edges[:, 0]], pos[tv.edges[:, 1]]], axis=1)
    lines = Line3DCollection(segs, linewidths=1.2, zorder=2)
    if color is None:
        lines.set_color(ACTUATOR_COLOR)
    else:
        values = colour_values(tv, color)[0][k]
        lines.set_array(values)
        lines.set_norm(norm)
        lines.set_cmap(cmap)
    ax.add_collection3d(lines)
    ax.scatter(pos[:, 0], pos[:, 1], pos[:, 2], s=3, color="#222222", depthshade=False, zorder=3)
    return lines


def _draw_obstacles(ax: Any, tv: TrajectoryView, lo: np.ndarray, hi: np.ndarray) -> None:
    """The scene's obstacles, each face cut to the view cube ``lo..hi`` (mplot3d does not
    clip), one translucent Poly3DCollection per obstacle in view, ``gid`` ``"obstacle:I"``."""
    if not tv.obstacles:
        return
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from .scene_mesh import clip_polygon, obstacle_meshes

    for mesh in obstacle_meshes(tv.obstacles, tv.terrain):
        verts = mesh["vertices"]
        polys = [q for f in mesh["faces"] if len(q := clip_polygon(verts[f], lo, hi)) >= 3]
        if polys:
            coll = Poly3DCollection(
                polys, facecolors="#7c8090", edgecolors="#3c3c46", linewidths=0.4, alpha=0.45, zorder=1
            )
            coll.set_gid(f"obstacle:{mesh['index']}")
            ax.add_collection3d(coll)


def _nice_step(x: float) -> float:
    """A round grid spacing (1, 2 or 5 times a power of ten) near ``x``."""
    e = 10 ** np.floor(np.log10(max(x, 1e-12)))
    return float(min((s * e for s in (1, 2, 5, 10)), key=lambda v: abs(v - x)))


def plot_snapshots(traj: Any, out: str | Path, n: int = 6, *, color: str | None = "length") -> Path:
    """Fig. 3 (and Fig. 7 for a morph): 3D views of the robot at ``n`` evenly spaced times.

    Parameters
    ----------
    traj : Trajectory or mapping
        Any object with the trajectory-format keys; a morph's ``target_points`` are drawn.
    out : str or Path
        Output file; ``.png``, ``.svg`` or ``.pdf``.
    n : int
        Number of snapshots (first and last frame included); fewer when the trajectory
        has fewer frames.
    color : {"length", "rate", None}
        Colour the actuators by length or rate with a shared colour bar, or draw them plain.

    Returns
    -------
    Path
    """
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    check_figure_path(out)
    tv = view(traj)
    frames = pick_frames(tv.n_frames, n)
    span = scene_box(tv, frames)
    cols = int(np.ceil(np.sqrt(len(frames))))
    rows = int(np.ceil(len(frames) / cols))
    norm = cmap = None
    if color is not None:
        _, lo, hi, cmap_name, label = colour_values(tv, color)
        norm, cmap = Normalize(lo, hi), colormaps[cmap_name]
    with style_context():
        fig = new_figure((3.2 * cols + (0.8 if color else 0), 3.0 * rows + 0.4))
        lines = None
        for i, k in enumerate(frames):
            ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
            lines = draw_robot_3d(ax, tv, int(k), span=span, color=color, norm=norm, cmap=cmap)
            ax.view_init(elev=22, azim=-60)
            ax.set_title(f"t = {tv.time[k]:.2f} s")
        title = _title(tv)
        if title:
            fig.suptitle(title)
        if color is not None and lines is not None:
            fig.colorbar(lines, ax=fig.axes, shrink=0.6, pad=0.04, label=label)
        return save_figure(fig, out)


def _title(tv: TrajectoryView) -> str:
    parts = [p for p in (tv.robot_name, tv.task) if p]
    return " - ".join(parts)


def plot_com_paths(runs: Mapping[str, Any], waypoints: Any, out: str | Path) -> Path:
    """Fig. 4: centre-of-mass paths of several runs, seen from above, against the waypoints.

    Parameters
    ----------
    runs : mapping of str to trajectory
        Label (legend entry, e.g. the objective) to trajectory.
    waypoints : array_like, shape (w, 2), or None
        The prescribed corners ``(x, y)`` (m), joined by a dashed line in visiting order.
    out : str or Path
        ``.png``, ``.svg`` or ``.pdf``.

    Returns
    -------
    Path
    """
    check_figure_path(out)
    if not isinstance(runs, Mapping) or not runs:
        raise InputError("plot_com_paths: runs must be a non-empty mapping of label to trajectory")
    views = {str(label): view(t) for label, t in runs.items()}
    wp = None
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 2 or not np.all(np.isfinite(wp)):
            raise InputError(f"plot_com_paths: waypoints must be a finite (w, 2) array, got shape {wp.shape}")
    with style_context():
        fig = new_figure((5.5, 5.0))
        ax = fig.add_subplot(1, 1, 1)
        if wp is not None and len(wp):
            ax.plot(wp[:, 0], wp[:, 1], **{**LIMIT_STYLE, "color": "#555555"}, label="prescribed path")
            ax.scatter(wp[:, 0], wp[:, 1], marker="s", s=30, color="black", zorder=3, label="waypoints")
            for i, (x, y) in enumerate(wp):
                ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for label, tv in views.items():
            (line,) = ax.plot(tv.com[:, 0], tv.com[:, 1], label=label)
            ax.plot(tv.com[0, 0], tv.com[0, 1], "o", color=line.get_color(), ms=5)
            ax.plot(tv.com[-1, 0], tv.com[-1, 1], "X", color=line.get_color(), ms=7)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("centre-of-mass path (o start, X end)")
        ax.legend(loc="best")
        return save_figure(fig, out)


def plot_constraint_history(traj: Any, out: str | Path) -> Path:
    """Fig. 5: longest and shortest actuator, smallest clearance, largest rate, over time.

    The length panel draws ``min_length`` and ``max_length`` dashed, the clearance panel
    the actuator ``diameter`` (eq. 2), the rate panel ``rate_limit`` when there is one.
    The clearance is the trajectory's recorded ``min_clearance`` when present, else the
    smallest distance between actuators sharing no joint computed from ``positions``.

    Parameters
    ----------
    traj : Trajectory or mapping
    out : str or Path
        ``.png``, ``.svg`` or ``.pdf``.

    Returns
    -------
    Path
    """
    check_figure_path(out)
    tv = view(traj)
    t = tv.time
    clearance = min_clearance_history(tv)
    with style_context():
        fig = new_figure((6.5, 7.0))
        ax1, ax2, ax3 = (fig.add_subplot(3, 1, i) for i in (1, 2, 3))
        ax1.plot(t, tv.lengths.max(axis=1), label="longest actuator")
        ax1.plot(t, tv.lengths.min(axis=1), label="shortest actuator")
        ax1.axhline(tv.max_length, **LIMIT_STYLE, label="length limits")
        ax1.axhline(tv.min_length, **LIMIT_STYLE)
        ax1.set_ylabel("length (m)")
        ax1.legend(loc="best")
        if np.all(np.isinf(clearance)):
            ax2.text(
                0.5, 0.5, "no two actuators without a shared joint", ha="center", va="center", transform=ax2.transAxes
            )
        else:
            ax2.plot(t, clearance, color="#2ca02c", label="smallest clearance")
        ax2.axhline(tv.diameter, **LIMIT_STYLE, label="actuator diameter")
        ax2.set_ylabel("clearance (m)")
        ax2.legend(loc="best")
        # Row k of the rates is applied from time[k] to time[k+1]: a step plot says so.
        ax3.step(t, np.abs(tv.length_rates).max(axis=1), where="post", color="#9467bd", label="largest |dL/dt|")
        if tv.rate_limit is not None:
            ax3.axhline(tv.rate_limit, **LIMIT_STYLE, label="rate limit")
        ax3.set_ylabel("rate (m/s)")
        ax3.set_xlabel("time (s)")
        ax3.legend(loc="best")
        for ax in (ax1, ax2, ax3):
            ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1)
        title = _title(tv)
        ax1.set_title(f"constraints over time{' - ' + title if title else ''}")
        fig.align_ylabels([ax1, ax2, ax3])
        return save_figure(fig, out)


#: Names the morph loop may use for each quantity, and the label drawn.
_HISTORY_KEYS = {
    "energy": (("energy", "e", "E"), "energy E (eq. 18)"),
    "chamfer": (("chamfer", "chamfer_distance"), "Chamfer distance (m)"),
    "hausdorff": (("hausdorff", "hausdorff_distance"), "Hausdorff distance (m)"),
}
_ITERATION_KEYS = ("iteration", "iterations", "iter", "step")


def plot_morph_history(history: Mapping[str, Any], out: str | Path) -> Path:
    """Morph progress: energy (eq. 18), Chamfer and Hausdorff distance per iteration.

    Parameters
    ----------
    history : mapping of str to array_like, each shape (N,)
        Equal-length arrays; ``energy``, ``chamfer`` and ``hausdorff`` are drawn with
        their labels, an ``iteration`` array (if any) is the x axis, every other numeric
        1-D array gets a panel of its own. A quantity that is positive and spans more
        than a decade is drawn on a log scale.
    out : str or Path
        ``.png``, ``.svg`` or ``.pdf``.

    Returns
    -------
    Path
    """
    check_figure_path(out)
    if not isinstance(history, Mapping) or not history:
        raise InputError("plot_morph_history: history must be a non-empty mapping of name to array")
    arrays: dict[str, np.ndarray] = {}
    for key, value in history.items():
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            continue  # non-numeric entries (labels, messages) are not plotted
        if arr.ndim != 1:
            raise InputError(f"plot_morph_history: history['{key}'] must be 1-D, got shape {arr.shape}")
        arrays[str(key)] = arr
    sizes = {k: len(v) for k, v in arrays.items()}
    if len(set(sizes.values())) > 1:
        raise InputError(f"plot_morph_history: history arrays must have equal lengths, got {sizes}")
    if not arrays or not next(iter(sizes.values())):
        raise InputError("plot_morph_history: history holds no numeric values")
    it_key = next((k for k in arrays if k.lower() in _ITERATION_KEYS), None)
    x = arrays.pop(it_key) if it_key else np.arange(next(iter(sizes.values())))
    panels: list[tuple[str, list[tuple[str, np.ndarray]]]] = []
    used: set[str] = set()
    found: dict[str, tuple[str, np.ndarray]] = {}
    for name, (aliases, label) in _HISTORY_KEYS.items():
        hit = next((k for k in arrays if k in aliases or k.lower() in aliases), None)
        if hit is not None:
            found[name] = (label, arrays[hit])
            used.add(hit)
    if "energy" in found:
        panels.append((found["energy"][0], [("energy", found["energy"][1])]))
    dist = [(n.capitalize(), found[n][1]) for n in ("chamfer", "hausdorff") if n in found]
    if dist:
        panels.append(("distance to target (m)", dist))
    panels += [(k, [(k, v)]) for k, v in arrays.items() if k not in used]
    with style_context():
        fig = new_figure((6.0, 2.3 * len(panels) + 0.4))
        for i, (ylabel, series) in enumerate(panels):
            ax = fig.add_subplot(len(panels), 1, i + 1)
            for name, y in series:
                ax.plot(x, y, marker="." if len(y) < 60 else None, label=name)
            values = np.concatenate([y for _, y in series])
            finite = values[np.isfinite(values)]
            if finite.size and np.all(finite > 0) and finite.max() > 10 * finite.min():
                ax.set_yscale("log")
            ax.set_ylabel(ylabel)
            if len(series) > 1:
                ax.legend(loc="best")
            if i == len(panels) - 1:
                ax.set_xlabel("iteration")
        fig.axes[0].set_title("shape morphing progress")
        return save_figure(fig, out)
