"""Tetrahedral-octahedral (FCC) lattice frameworks: the octet truss and the paper's pyramid.

Every lattice point has twelve nearest neighbours at the edge length; joining them gives
a truss of regular tetrahedra and octahedra, infinitesimally rigid and with many
self-stresses (redundant actuators).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["nearest_neighbour_edges", "octet_points", "pyramid_layers_points"]


def nearest_neighbour_edges(points: np.ndarray, edge_length: float) -> np.ndarray:
    """All pairs at distance ``edge_length`` (to 1e-6 relative), shape ``(m, 2)``, sorted."""
    pairs = cKDTree(points).query_pairs(edge_length * (1 + 1e-6), output_type="ndarray")
    d = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    pairs = pairs[np.abs(d - edge_length) <= 1e-6 * edge_length]
    pairs = np.sort(pairs, axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))].astype(np.int64)


def octet_points(nx: int, ny: int, nz: int, edge_length: float = 1.0) -> np.ndarray:
    """FCC lattice points of ``nx * ny * nz`` cubic cells (corners and face centres).

    The cube side is ``edge_length * sqrt(2)`` so that nearest neighbours are
    ``edge_length`` apart. The block rests on z = 0.
    """
    a = edge_length * np.sqrt(2.0)
    g = np.stack(
        np.meshgrid(np.arange(2 * nx + 1), np.arange(2 * ny + 1), np.arange(2 * nz + 1), indexing="ij"), axis=-1
    ).reshape(-1, 3)
    fcc = g[g.sum(axis=1) % 2 == 0]  # FCC = integer points with even coordinate sum, in half-cells
    return fcc.astype(np.float64) * (a / 2.0)


def pyramid_layers_points(sides: tuple[int, ...], edge_length: float = 1.0) -> np.ndarray:
    """Triangular layers of an FCC stack, bottom first: layer ``k`` has ``sides[k]`` points per side.

    Each layer sits in the hollows of the one below (ABC stacking), so each upper point
    touches three lower ones: the layers of a (truncated) tetrahedral pyramid.
    """
    h = edge_length * np.sqrt(2.0 / 3.0)
    pts = []
    for k, s in enumerate(sides):
        # Layer k is shifted by k times the centroid offset of a unit triangle.
        offset = k * np.array([0.5, np.sqrt(3) / 6.0]) * edge_length
        for row in range(s):
            for col in range(s - row):
                xy = np.array([col + 0.5 * row, row * np.sqrt(3) / 2.0]) * edge_length + offset
                pts.append([xy[0], xy[1], k * h])
    return np.asarray(pts, dtype=np.float64)
