"""Planning to a goal over terrain and around obstacles: the roll-graph search.

See ``docs/planning.md``. :func:`plan` is pure (no I/O); :func:`write_plan` writes the
run folder (trajectory, plan, figure, summary).
"""

from __future__ import annotations

from .planner import PlanOptions, PlanResult, place_in_scene, plan
from .search import SearchOptions

__all__ = ["PlanOptions", "PlanResult", "SearchOptions", "place_in_scene", "plan"]
