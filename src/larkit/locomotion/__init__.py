"""Locomotion (paper section IV): contacts, support polygon, rolling, waypoints, the CoM controller.

See ``docs/locomotion.md``. The motion step, the objectives and the plotting are imported
only when a run needs them.
"""

from __future__ import annotations

from .contacts import SupportPolygon, contact_rows, contact_vertices, height_above_ground, support_polygon
from .controller import COSTS, LocomotionOptions
from .paths import WaypointFileError, WaypointPath, distance_to_polyline, load_waypoints, resolve_path, s_curve
from .rolling import Pivot, RollError, RollResult, choose_pivot, roll_until_supported, rotate_about_axis, settle
from .rundir import resume_locomotion, run_locomotion
from .setup import frames

__all__ = [
    "COSTS",
    "LocomotionOptions",
    "Pivot",
    "RollError",
    "RollResult",
    "SupportPolygon",
    "WaypointFileError",
    "WaypointPath",
    "choose_pivot",
    "contact_rows",
    "contact_vertices",
    "distance_to_polyline",
    "frames",
    "height_above_ground",
    "load_waypoints",
    "resolve_path",
    "resume_locomotion",
    "roll_until_supported",
    "rotate_about_axis",
    "run_locomotion",
    "s_curve",
    "settle",
    "support_polygon",
]
