"""The self-contained interactive viewer: one HTML file, its script and data inline.

The page (``larkit/outputs/viewer/viewer.html``, ``viewer.js``, ``viewer.css``) is a small
canvas-2D renderer written for larkit: rotate (drag), zoom (wheel), a time slider, play
and pause, actuators coloured by length or rate with a colour bar, the ground grid (bent
over the recorded terrain), the obstacles of a planning scene (:mod:`.scene_mesh`), the
centre-of-mass path, waypoints, and the target points of a morph. Everything it needs
is embedded, and its Content-Security-Policy forbids any fetch, so it works offline.

The trajectory is embedded as JSON in ``<script type="application/json"
id="larkit-data">`` (keys in ``docs/outputs.md``); :func:`read_viewer_data` reads it back.
"""

from __future__ import annotations

import html as _html
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ._style import colour_values, pick_frames, scene_box
from .scene_mesh import obstacle_meshes
from .view import TrajectoryView

__all__ = ["VIEWER_DIR", "read_viewer_data", "viewer_data", "write_html"]

VIEWER_DIR = Path(__file__).resolve().parent / "viewer"
#: Embedded coordinates, lengths and times are rounded to this many decimals
#: (1 micrometre, 1 micrometre per second, 1 microsecond): far below what can be seen.
DECIMALS = 6
_LUT_SIZE = 64


def _lut(cmap_name: str) -> list[list[int]]:
    from matplotlib import colormaps

    rgb = colormaps[cmap_name](np.linspace(0, 1, _LUT_SIZE))[:, :3]
    return np.round(rgb * 255).astype(int).tolist()


def _r(a: np.ndarray) -> Any:
    return np.round(np.asarray(a, dtype=np.float64), DECIMALS).tolist()


def viewer_data(
    tv: TrajectoryView,
    *,
    color: str = "length",
    fps: float = 20.0,
    max_frames: int = 2000,
    axial_force: np.ndarray | None = None,
) -> dict[str, Any]:
    """The JSON document the viewer reads: the selected frames of ``tv`` and how to draw them.

    Parameters
    ----------
    tv : TrajectoryView
    color : {"length", "rate"}
        Colouring shown first (both are embedded).
    fps : float
        Playback frames per second.
    max_frames : int
        At most this many frames, evenly spaced, first and last kept.
    axial_force : ndarray (T, m), optional
        Actuator forces (N, tension positive; :mod:`larkit.statics`): adds the colouring
        ``"force"`` (and ``axial_force`` rows), which ``color`` may then select.

    Returns
    -------
    dict
        ``positions`` is ``(T', 3n)`` vertex-major per frame, ``lengths`` and
        ``length_rates`` ``(T', m)``, ``frames`` the source frame indices; see
        ``docs/outputs.md`` for every key.
    """
    if color != "force" or axial_force is None:
        colour_values(tv, color)
    if not (np.isfinite(fps) and 0 < fps <= 120):
        raise InputError(f"--fps: expected a frame rate in (0, 120], got {fps}")
    frames = pick_frames(tv.n_frames, max_frames)
    span = scene_box(tv, frames)
    pos = tv.positions[frames]
    lo, hi = pos.min(axis=(0, 1)), pos.max(axis=(0, 1))
    if tv.target_points is not None and len(tv.target_points):
        lo, hi = np.minimum(lo, tv.target_points.min(axis=0)), np.maximum(hi, tv.target_points.max(axis=0))
    centre = 0.5 * (lo + hi)
    centre[2] = max(centre[2], span / 3)
    travel = float(np.max(np.ptp(tv.com[frames, :2], axis=0))) if len(frames) > 1 else 0.0
    meshes = obstacle_meshes(tv.obstacles, tv.terrain)
    glo, ghi = lo[:2].copy(), hi[:2].copy()
    for mesh in meshes:  # the ground reaches under every obstacle too
        xy = mesh["vertices"][:, :2]
        glo, ghi = np.minimum(glo, xy.min(axis=0)), np.maximum(ghi, xy.max(axis=0))
    terrain = None
    if tv.terrain is not None:
        # Heights on a grid over everything the camera can look at (the frames' and the
        # obstacles' extent plus the ground grid's reach), bilinearly interpolated by the viewer.
        n_grid = 129
        x0, y0 = glo - 1.3 * span
        x1, y1 = ghi + 1.3 * span
        X, Y = np.meshgrid(np.linspace(x0, x1, n_grid), np.linspace(y0, y1, n_grid))
        H = tv.ground_height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        terrain = {"x0": float(x0), "y0": float(y0), "x1": float(x1), "y1": float(y1), "n": n_grid, "heights": _r(H)}
    colours = {}
    for mode in ("length", "rate"):
        _, vmin, vmax, cmap_name, label = colour_values(tv, mode)
        colours[mode] = {"min": vmin, "max": vmax, "label": label, "lut": _lut(cmap_name)}
    force_rows = None
    if axial_force is not None:
        f = np.nan_to_num(np.asarray(axial_force, dtype=np.float64)[frames])  # NaN: a non-rigid frame
        top = float(np.max(np.abs(f))) or 1.0
        colours["force"] = {"min": -top, "max": top, "label": "axial force (N, tension +)", "lut": _lut("coolwarm")}
        force_rows = _r(f)
    colours["default"] = color  # type: ignore[assignment]
    return {
        "format": "larkit-viewer",
        "version": 1,
        "robot_name": tv.robot_name,
        "task": tv.task,
        "n_frames": len(frames),
        "source_frames": tv.n_frames,
        "n_vertices": int(tv.positions.shape[1]),
        "n_edges": tv.n_edges,
        "frames": frames.tolist(),
        "time": _r(tv.time[frames]),
        "edges": tv.edges.tolist(),
        "positions": _r(pos.reshape(len(frames), -1)),
        "lengths": _r(tv.lengths[frames]),
        "length_rates": _r(tv.length_rates[frames]),
        "com": _r(tv.com[frames]),
        "contacts": None if tv.contacts is None else tv.contacts[frames].astype(int).tolist(),
        "limits": {
            "min_length": tv.min_length,
            "max_length": tv.max_length,
            "diameter": tv.diameter,
            "rate_limit": tv.rate_limit,
        },
        "target_points": None if tv.target_points is None else _r(tv.target_points),
        "faces": None if tv.faces is None else tv.faces.tolist(),
        "waypoints": None if tv.waypoints is None else _r(tv.waypoints),
        "terrain": terrain,
        "scene_name": None if tv.scene is None else tv.scene.name,
        "obstacles": [
            {"type": o["type"], "index": o["index"], "vertices": _r(o["vertices"]), "faces": o["faces"]} for o in meshes
        ],
        "span": span,
        "scene_centre": _r(centre),
        "follow": bool(travel > 0.5 * span),
        "fps": float(fps),
        "color": colours,
        **({"axial_force": force_rows} if force_rows is not None else {}),
    }


def _embed_json(doc: dict[str, Any]) -> str:
    # "<" only occurs inside JSON strings, where \u003c means the same: no "</script>" can end the tag.
    return json.dumps(doc, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def write_html(
    tv: TrajectoryView,
    out: Path,
    *,
    color: str = "length",
    fps: float = 20.0,
    max_frames: int = 2000,
    axial_force: np.ndarray | None = None,
) -> Path:
    """Write the viewer page for ``tv`` to ``out`` and return the path (``axial_force``: see :func:`viewer_data`)."""
    doc = viewer_data(tv, color=color, fps=fps, max_frames=max_frames, axial_force=axial_force)
    template = (VIEWER_DIR / "viewer.html").read_text(encoding="utf-8")
    title = " - ".join(p for p in (tv.robot_name, tv.task) if p) or "larkit trajectory"
    meta = (
        f"{doc['n_vertices']} vertices, {doc['n_edges']} actuators, {tv.n_frames} frames over "
        f"{tv.time[-1] - tv.time[0]:.3g} s" + (f" (showing {doc['n_frames']})" if doc["n_frames"] < tv.n_frames else "")
    )
    parts = {
        "__LARKIT_TITLE__": _html.escape(f"larkit: {title}"),
        "__LARKIT_META__": _html.escape(meta),
        "__LARKIT_CSS__": (VIEWER_DIR / "viewer.css").read_text(encoding="utf-8"),
        "__LARKIT_JS__": (VIEWER_DIR / "viewer.js").read_text(encoding="utf-8").replace("</script", "<\\/script"),
        "__LARKIT_DATA__": _embed_json(doc),
    }
    # One pass, so text inside the data can never be taken for a placeholder.
    page = re.sub("|".join(parts), lambda mt: parts[mt.group(0)], template)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return out


_DATA_RE = re.compile(r'<script type="application/json" id="larkit-data">(.*?)</script>', re.S)


def read_viewer_data(path: str | Path) -> dict[str, Any]:
    """The JSON document embedded in a viewer page written by :func:`write_html`."""
    text = Path(path).read_text(encoding="utf-8")
    found = _DATA_RE.search(text)
    if found is None:
        raise InputError(f"{path}: no <script id='larkit-data'> in this file; is it a larkit viewer page?")
    return json.loads(found.group(1))
