"""Animations and the interactive viewer of a trajectory: ``render(traj, out)``."""

from __future__ import annotations

__all__: list[str] = []
