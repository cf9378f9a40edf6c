"""Shape morphing of paper §V: targets, outer mesh, projection (eq. 21), energy (eq. 18-22), the loop.

See ``docs/morphing.md`` for the algorithm as implemented and where it departs from the paper.
"""

from __future__ import annotations

from .energy import EnergyTerms, descent_direction, energy, gershgorin_bound, spring_matrix
from .metrics import ShapeDistances, shape_distances
from .outer_mesh import OuterMesh, outer_mesh
from .placement import Similarity, align_target
from .projection import B_matrix, Projection, barycentric_matrix, closest_points
from .setup import frames
from .targets import BUILTIN_TARGETS, load_target, place_target, sample_surface

__all__ = [
    "BUILTIN_TARGETS",
    "B_matrix",
    "EnergyTerms",
    "OuterMesh",
    "Projection",
    "ShapeDistances",
    "Similarity",
    "align_target",
    "barycentric_matrix",
    "closest_points",
    "descent_direction",
    "energy",
    "frames",
    "gershgorin_bound",
    "load_target",
    "outer_mesh",
    "place_target",
    "sample_surface",
    "shape_distances",
    "spring_matrix",
]
