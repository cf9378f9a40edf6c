"""Locomotion (paper section IV): contacts, support polygon, rolling, waypoints, the CoM controller.

Import the pieces from their modules; the controller (``larkit.locomotion.controller``)
imports the motion step and is loaded only when used.
"""

from __future__ import annotations

from .contacts import SupportPolygon, contact_rows, contact_vertices, height_above_ground, support_polygon
from .rolling import Pivot, RollError, RollResult, choose_pivot, roll_until_supported, rotate_about_axis, settle

__all__ = [
    "Pivot",
    "RollError",
    "RollResult",
    "SupportPolygon",
    "choose_pivot",
    "contact_rows",
    "contact_vertices",
    "height_above_ground",
    "roll_until_supported",
    "rotate_about_axis",
    "settle",
    "support_polygon",
]
