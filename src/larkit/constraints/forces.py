r"""Static force constraints: actuator force limits, friction and contact pressure.

The rows are linear functionals of the elastic equilibrium of :mod:`larkit.statics` (the
axial forces ``t`` and the contact reactions ``r``), scaled to be dimensionless so the
step's margin means the same for each:

* compression of actuator ``k``: ``g = (c_max + t_k) / c_max``;
* tension: ``g = (t_max - t_k) / t_max``;
* friction at contact ``j``, facet ``i`` of an inscribed polygonal cone of ``F`` facets:
  ``g = (mu cos(pi/F) f_n - f_t . (cos a_i, sin a_i)) / W_c`` with ``W_c`` the weight
  over the number of contacts;
* contact pressure: ``g = f_n / W_c`` (a contact must push, not pull);
* when the framework with its contacts is not infinitesimally rigid: one row ``g = -1``
  without gradient (no force is defined there); with unilateral contacts, a pose that tips
  once the pulling contacts are released has no rows: it is a roll, not a force violation.

Gradients come from :func:`larkit.statics.functional_gradient`: the derivative of the
equilibrium solution with respect to the positions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..model import Robot
from ._block import Block

__all__ = ["FORCE_COMPRESSION", "FORCE_FRICTION", "FORCE_NORMAL", "FORCE_RIGID", "FORCE_TENSION", "ForceOptions"]

#: ``members[:, 0]`` of a FORCE row: which force quantity it bounds.
FORCE_COMPRESSION, FORCE_TENSION, FORCE_FRICTION, FORCE_NORMAL, FORCE_RIGID = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class ForceOptions:
    """Static force constraints of the step (``ConstraintOptions.forces``).

    Attributes
    ----------
    mu : float
        Friction coefficient between a joint and the ground.
    facets : int
        Facets of the polygonal friction cone (>= 8), inscribed in the exact cone.
    friction, pressure : bool
        Whether to keep the friction cone and ``f_n >= 0`` (the force limits of the
        robot's ``limits`` are always kept when given).
    contact_model : {"pinned", "unilateral"}
        As :func:`larkit.statics.solve_statics`.
    gravity : float
        m/s^2.
    contacts : tuple of int or None
        The contact vertices; ``None``: the step's held vertices, else the vertices on the
        ground.
    """

    mu: float = 0.5
    facets: int = 8
    friction: bool = True
    pressure: bool = True
    contact_model: str = "pinned"
    gravity: float = 9.81
    contacts: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.mu, (int, float)) and math.isfinite(self.mu) and self.mu > 0):
            raise InputError(f"--mu: must be a positive number, got {self.mu!r}")
        if not (isinstance(self.facets, int) and self.facets >= 8):
            raise InputError(f"forces.facets: the friction cone needs >= 8 facets, got {self.facets!r}")
        if self.contact_model not in ("pinned", "unilateral"):
            raise InputError(f"forces.contact_model: expected 'pinned' or 'unilateral', got {self.contact_model!r}")


def with_held_contacts(constraints: Any, free: np.ndarray) -> Any:
    """``constraints`` with ``forces.contacts`` set to the vertices whose x, y and z are all
    held by the step (``free`` ``(3n,)`` is 0 on held coordinates)."""
    held = np.flatnonzero(np.all(np.asarray(free).reshape(-1, 3) == 0, axis=1))
    if not held.size:  # a step that holds nothing (a morph): the vertices on the ground carry it
        return constraints
    return replace(constraints, forces=replace(constraints.forces, contacts=tuple(int(v) for v in held)))


def describe_force(members: np.ndarray, edge_name) -> str:
    """A line naming one FORCE row (``members`` ``(3,)``)."""
    sub, a, b = (int(v) for v in members)
    if sub == FORCE_COMPRESSION:
        return f"compression limit actuator {edge_name(a)}"
    if sub == FORCE_TENSION:
        return f"tension limit actuator {edge_name(a)}"
    if sub == FORCE_FRICTION:
        return f"friction cone at contact vertex {a} (facet {b})"
    if sub == FORCE_NORMAL:
        return f"contact vertex {a} must push (f_n >= 0)"
    return "statics: the framework with its contacts is not infinitesimally rigid"


def force_block(
    robot: Robot,
    positions: np.ndarray,
    options: ForceOptions,
    terrain: object | None,
    within: float = math.inf,
) -> Block:
    """The FORCE rows with ``g < within`` at ``positions``: values, members, dense gradients."""
    from ..statics import functional_gradient, solve_statics
    from ..statics.history import ground_normals
    from ..terrain import contact_vertices

    n, m = robot.n_vertices, robot.n_edges
    N = 3 * n
    if options.contacts is not None:
        contacts = np.asarray(options.contacts, dtype=np.int64)
    else:
        contacts = contact_vertices(positions, terrain)
    nrm = ground_normals(positions, contacts, terrain)
    res = solve_statics(
        robot,
        positions,
        contacts,
        gravity=options.gravity,
        normals=nrm,
        on_flexible="nan",
        contact_model=options.contact_model,
    )
    if not res.rigid and options.contact_model == "unilateral" and len(res.lifted):
        # The feet that carry it cannot hold it: it tips. That is a roll (section IV), which
        # the controller carries out and whose landing it checks, not a force violation.
        return Block(np.zeros(0), np.zeros((0, 3), np.int64), np.zeros((0, N), np.int64), np.zeros((0, N)))
    if not res.rigid:
        return Block(np.array([-1.0]), np.array([[FORCE_RIGID, -1, -1]]), np.zeros((1, 1), np.int64), np.zeros((1, 1)))
    lim = robot.limits
    c = res.contacts
    nc = len(c)
    values: list[np.ndarray] = []
    members: list[np.ndarray] = []
    Ft: list[np.ndarray] = []
    Fr: list[np.ndarray] = []
    t = res.axial_force
    eye = np.eye(m)
    if lim.max_compression is not None:
        values.append((lim.max_compression + t) / lim.max_compression)
        members.append(np.stack([np.full(m, FORCE_COMPRESSION), np.arange(m), np.full(m, -1)], axis=1))
        Ft.append(eye / lim.max_compression)
        Fr.append(np.zeros((m, 3 * nc)))
    if lim.max_tension is not None:
        values.append((lim.max_tension - t) / lim.max_tension)
        members.append(np.stack([np.full(m, FORCE_TENSION), np.arange(m), np.full(m, -1)], axis=1))
        Ft.append(-eye / lim.max_tension)
        Fr.append(np.zeros((m, 3 * nc)))
    if nc and (options.friction or options.pressure):
        from ..statics.carrying import _tangents

        Wc = res.weight / nc
        normals = res.normals
        t1, t2 = _tangents(normals)
        f = res.contact_force[c]
        rows: list[np.ndarray] = []  # (3,) weights on one contact's reaction
        which: list[tuple[int, int, int]] = []
        if options.friction:
            ang = 2 * np.pi * np.arange(options.facets) / options.facets
            inner = options.mu * math.cos(math.pi / options.facets)
            for j in range(nc):
                for i, a in enumerate(ang):
                    rows.append(inner * normals[j] - math.cos(a) * t1[j] - math.sin(a) * t2[j])
                    which.append((FORCE_FRICTION, int(c[j]), i))
        if options.pressure:
            for j in range(nc):
                rows.append(normals[j])
                which.append((FORCE_NORMAL, int(c[j]), -1))
        contact_of = {int(v): j for j, v in enumerate(c)}
        W = np.zeros((len(rows), 3 * nc))
        for r, (vec, (_, v, _)) in enumerate(zip(rows, which, strict=True)):
            j = contact_of[v]
            W[r, 3 * j : 3 * j + 3] = vec / Wc
        values.append(W @ f.reshape(-1))
        members.append(np.asarray(which, dtype=np.int64))
        Ft.append(np.zeros((len(rows), m)))
        Fr.append(W)
    if not values:
        return Block(np.zeros(0), np.zeros((0, 3), np.int64), np.zeros((0, N), np.int64), np.zeros((0, N)))
    g = np.concatenate(values)
    mem = np.concatenate(members).astype(np.int64)
    keep = np.flatnonzero(g < within)
    if not keep.size:
        return Block(np.zeros(0), np.zeros((0, 3), np.int64), np.zeros((0, N), np.int64), np.zeros((0, N)))
    grad = functional_gradient(robot, positions, res, np.concatenate(Ft)[keep], np.concatenate(Fr)[keep])
    cols = np.broadcast_to(np.arange(N), (keep.size, N)).copy()
    return Block(g[keep], mem[keep], cols, grad)
