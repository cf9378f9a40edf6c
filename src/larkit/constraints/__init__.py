"""Feasibility constraints ``g(x) >= 0`` with gradients (Definition 1, eq. 1, 2, 12).

See ``docs/feasibility.md`` for the constraints as implemented and their conventions.
"""

from __future__ import annotations

from ._core import ConstraintKind, ConstraintOptions, ConstraintSet, evaluate_constraints
from .broadphase import all_pairs, candidate_pairs
from .forces import ForceOptions
from .segments import SegmentDistance, segment_distance

__all__ = [
    "ConstraintKind",
    "ConstraintOptions",
    "ConstraintSet",
    "ForceOptions",
    "SegmentDistance",
    "all_pairs",
    "candidate_pairs",
    "evaluate_constraints",
    "segment_distance",
]
