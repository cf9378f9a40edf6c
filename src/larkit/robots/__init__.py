"""Built-in robots, by name.

``get_robot(name)`` returns a :class:`~larkit.model.Robot` in its nominal
configuration, resting on the ground plane z = 0. ``list_robots()`` names them.
See ``docs/robots.md`` for each construction and the grounds for the default limits.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..errors import InputError
from ..model import ActuatorLimits, Robot
from ._lattice import nearest_neighbour_edges, octet_points, pyramid_layers_points

__all__ = [
    "DEFAULT_LIMITS",
    "FORCE_LIMITS",
    "PYRAMID34_REMOVED_EDGES",
    "get_robot",
    "list_robots",
    "octet_lattice",
    "pyramid34",
]

#: Limits for unit-edge built-in robots (m, m/s). Members of 0.5-2.0 m (4:1, well inside
#: the >10:1 of pneumatic reel actuators, and spanning the 1.15-2.4 m of built
#: variable-geometry trusses scaled to a 1 m lattice), 0.1 m diameter (the closest
#: non-adjacent members of the lattice are 0.71 m apart at rest), 0.87 m/s rate limit
#: (the reel actuators' measured top speed).
DEFAULT_LIMITS = ActuatorLimits(min_length=0.5, max_length=2.0, diameter=0.1, rate_limit=0.87, min_angle=0.0)

#: :data:`DEFAULT_LIMITS` with the statics parameters of docs/statics.md (assumptions, stated
#: there): a 1.5 kg electric lead-screw actuator of 0.5-2 m rated 500 N either way, the
#: default stiffness. With the 1 kg joints the robot weighs 196 kg.
FORCE_LIMITS = replace(DEFAULT_LIMITS, mass=1.5, max_compression=500.0, max_tension=500.0)

#: The nine edges removed from the 117-edge 15-10-6-3 lattice stack to make ``pyramid34``:
#: a matching (no joint loses more than one actuator) chosen greedily to keep the
#: smallest non-zero singular value of R as large as possible (0.353 against 0.470 for
#: the full stack); rank 96 = 3*34 - 6 stays, so 108 - 96 = 12 actuators are redundant.
PYRAMID34_REMOVED_EDGES = ((3, 8), (5, 15), (6, 19), (7, 21), (10, 20), (16, 17), (26, 29), (30, 33), (31, 32))


def pyramid34(edge_length: float = 1.0, limits: ActuatorLimits = DEFAULT_LIMITS) -> Robot:
    """The paper's robot: a 34-vertex, 108-actuator tetrahedral pyramid (Fig. 1, 3, 7).

    Four triangular FCC layers of 15, 10, 6 and 3 points (a truncated tetrahedral
    pyramid) joined at unit distance give 117 actuators of rank 96; removing
    :data:`PYRAMID34_REMOVED_EDGES` leaves 108 with the rank unchanged.
    """
    points = pyramid_layers_points((5, 4, 3, 2), edge_length)
    edges = nearest_neighbour_edges(points, edge_length)
    removed = {tuple(e) for e in PYRAMID34_REMOVED_EDGES}
    edges = np.array([e for e in edges.tolist() if tuple(e) not in removed], dtype=np.int64)
    return Robot("pyramid34", points, edges, limits)


def octet_lattice(
    nx: int, ny: int, nz: int, edge_length: float = 1.0, limits: ActuatorLimits = DEFAULT_LIMITS
) -> Robot:
    """An octet-truss block of ``nx * ny * nz`` cubic cells (about 24 actuators a cell)."""
    for name, v in (("nx", nx), ("ny", ny), ("nz", nz)):
        if not isinstance(v, (int, np.integer)) or v < 1:
            raise InputError(f"octet lattice: {name} must be a positive integer, got {v!r}")
    points = octet_points(nx, ny, nz, edge_length)
    return Robot(f"octet-{nx}x{ny}x{nz}", points, nearest_neighbour_edges(points, edge_length), limits)


def _tetrahedron() -> Robot:
    p = [[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0.5, np.sqrt(3) / 6, np.sqrt(2 / 3)]]
    return Robot("tetrahedron", np.array(p), np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]), DEFAULT_LIMITS)


def _octahedron() -> Robot:
    # Resting on a face: the two opposite triangles of a unit-edge octahedron.
    h = np.sqrt(2 / 3)
    bottom = [[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]]
    top = [[0.5, -np.sqrt(3) / 6, h], [1.0, np.sqrt(3) / 3, h], [0.0, np.sqrt(3) / 3, h]]
    p = np.array(bottom + top, dtype=float)
    return Robot("octahedron", p, nearest_neighbour_edges(p, 1.0), DEFAULT_LIMITS)


def _braced_cube() -> Robot:
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    cube_edges = nearest_neighbour_edges(corners, 1.0)
    # Face diagonals joining the even corners form an inscribed tetrahedron; every odd
    # corner then hangs on three non-coplanar cube edges: 18 = 3*8 - 6 actuators, rigid.
    even = [i for i in range(8) if corners[i].sum() % 2 == 0]
    diagonals = [[a, b] for ai, a in enumerate(even) for b in even[ai + 1 :]]
    return Robot("braced-cube", corners, np.vstack([cube_edges, diagonals]), DEFAULT_LIMITS)


def _bipyramid(
    apex_low_in_plane: bool = False, brace: bool = False, drop_edge: bool = False
) -> tuple[np.ndarray, list]:
    h = np.sqrt(2 / 3)
    tri = [[0, 0, h], [1, 0, h], [0.5, np.sqrt(3) / 2, h]]
    c = [0.5, np.sqrt(3) / 6]
    low = [c[0], c[1], h] if apex_low_in_plane else [c[0], c[1], 0.0]
    p = np.array([*tri, low, [c[0], c[1], 2 * h]])
    edges = [[0, 1], [0, 2], [1, 2], [0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4]]
    if drop_edge:
        edges.remove([1, 2])
    if brace:
        edges.append([3, 4])
    if apex_low_in_plane:
        p[:, 2] -= h  # rest the flat tetrahedron's plane on the ground
    return p, edges


def _fig2(kind: str) -> Robot:
    if kind == "nonrigid":
        p, e = _bipyramid(drop_edge=True)
    elif kind == "minimal":
        p, e = _bipyramid()
    elif kind == "degenerate":
        p, e = _bipyramid(apex_low_in_plane=True)
    else:
        p, e = _bipyramid(brace=True)
    return Robot(f"fig2-{kind}", p, np.array(e), DEFAULT_LIMITS)


_BUILTINS: dict[str, tuple[str, Callable[[], Robot]]] = {
    "tetrahedron": ("regular tetrahedron, 4 vertices, 6 actuators, minimally rigid", _tetrahedron),
    "octahedron": ("regular octahedron, 6 vertices, 12 actuators, minimally rigid", _octahedron),
    "braced-cube": ("unit cube braced by an inscribed tetrahedron, 8 vertices, 18 actuators", _braced_cube),
    "fig2-nonrigid": ("Fig. 2(i): triangular bipyramid missing one actuator, one flex", lambda: _fig2("nonrigid")),
    "fig2-minimal": ("Fig. 2(ii): triangular bipyramid, minimally infinitesimally rigid", lambda: _fig2("minimal")),
    "fig2-degenerate": (
        "Fig. 2(iii): same graph, one apex in the triangle's plane: rigid, not infinitesimally rigid",
        lambda: _fig2("degenerate"),
    ),
    "fig2-overbraced": (
        "Fig. 2(iv): bipyramid plus the apex-apex actuator, one self-stress",
        lambda: _fig2("overbraced"),
    ),
    "pyramid34": ("the paper's robot: 34 vertices, 108 actuators, 12 redundant", pyramid34),
    "pyramid34-forces": (
        "pyramid34 with force parameters: 1.5 kg actuators, +-500 N limits (docs/statics.md)",
        lambda: pyramid34(limits=FORCE_LIMITS),
    ),
}

_OCTET = re.compile(r"^octet-(\d+)x(\d+)x(\d+)$")


def list_robots() -> list[tuple[str, str]]:
    """``(name, description)`` of every built-in robot; ``octet-NXxNYxNZ`` stands for any size."""
    return [(k, v[0]) for k, v in _BUILTINS.items()] + [
        ("octet-NXxNYxNZ", "octet-truss block of NX*NY*NZ cells, e.g. octet-4x4x4 (365 vertices, 1,728 actuators)")
    ]


def get_robot(name: str) -> Robot:
    """A built-in robot by name; raises :class:`InputError` naming the known ones otherwise."""
    if name in _BUILTINS:
        return _BUILTINS[name][1]()
    match = _OCTET.match(name)
    if match:
        nx, ny, nz = (int(g) for g in match.groups())
        if nx * ny * nz > 20_000:
            raise InputError(f"robot {name!r}: {nx * ny * nz} cells is more than the 20,000 larkit builds")
        return octet_lattice(nx, ny, nz)
    known = ", ".join(k for k, _ in list_robots())
    raise InputError(f"unknown robot {name!r}: not a built-in name ({known}) nor an existing file")
