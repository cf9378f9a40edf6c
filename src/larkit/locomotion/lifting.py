"""Which ground contacts may lift: trailing contacts released so a many-contact robot can tip.

The paper's controller holds every contact in x, y and z (eq. 6). A simplex face (three
contacts) needs all three to support the centre of mass, but a lattice robot lies on a
face with many coplanar contacts (octet-2x2x1: 13), and holding all of them pins the
whole bottom layer: the rest of the truss then has to carry the centre of mass over the
leading edge alone, which the length limits forbid (measured: octet-2x2x1's centre of
mass stops 0.064 m short of the edge with an actuator at its 2.0 m limit;
docs/planning.md).

:func:`liftable_contacts` releases the trailing contacts, those farthest behind along the
direction of motion, as long as the support polygon of the contacts still held keeps the
centre of mass at least ``margin`` inside (so the robot stays supported whatever the
released contacts do). A released contact keeps its x and y (no slip while it touches)
and may rise: its height is left to the step, above the ground by the ground constraint.
Once it is off the ground it is an ordinary free vertex.
"""

from __future__ import annotations

import numpy as np

from .contacts import support_polygon

__all__ = ["liftable_contacts"]


def liftable_contacts(
    positions: np.ndarray, contacts: np.ndarray, com_xy: np.ndarray, direction: np.ndarray, margin: float
) -> np.ndarray:
    """The contacts that may lift, trailing first.

    Parameters
    ----------
    positions : ndarray (n, 3)
        Configuration (m).
    contacts : ndarray of int (c,)
        The contact vertices.
    com_xy : ndarray (2,)
        The centre of mass's ground projection (m).
    direction : ndarray (2,)
        Horizontal direction of the commanded motion (need not be unit; zero: none lift).
    margin : float
        The centre of mass stays at least this far (m) inside the support polygon of the
        contacts still held.

    Returns
    -------
    ndarray of int
        A subset of ``contacts`` (empty for a simplex face: no contact of three can go
        without the centre of mass leaving the support).
    """
    contacts = np.asarray(contacts, dtype=np.int64)
    d = np.asarray(direction, dtype=np.float64)
    norm = float(np.hypot(*d))
    if contacts.size <= 3 or norm == 0.0:
        return np.zeros(0, dtype=np.int64)
    along = positions[contacts, :2] @ (d / norm)
    order = np.argsort(along, kind="stable")  # trailing first; ties by index: deterministic
    held = np.ones(contacts.size, dtype=bool)
    for k in order:
        held[k] = False
        rest = contacts[held]
        if rest.size < 3 or support_polygon(positions, rest).signed_distance(com_xy) < margin:
            held[k] = True
            break  # the next ones lie farther forward: keep them all
    return contacts[~held]
