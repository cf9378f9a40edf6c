"""Frames: what a task loop yields, one per configuration it reaches.

A task (locomotion, morphing) is a generator of :class:`Frame` objects that does no I/O;
the record (:mod:`larkit.rundir`), the checker and the figures consume the frames or the
trajectory they make. The generator's return value (``StopIteration.value``) is the
:class:`Stop` that says why it ended.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Frame", "Stop"]


@dataclass(frozen=True)
class Frame:
    """One configuration reached by a task.

    Attributes
    ----------
    time : float
        Time of the frame (s).
    positions : ndarray, shape (n, 3)
        Vertex positions (m). Owned by the task loop: copy it before modifying it.
    length_rates : ndarray, shape (m,), or None
        The commanded actuator rates that took the robot from the previous frame to this
        one (m/s); None for a start frame.
    contacts : ndarray, shape (n,), bool, or None
        Vertices on the ground (locomotion); None when the task records none.
    rolled : bool
        Reached by a roll (paper section IV-D) rather than by a commanded step alone.
    records : dict of str to numpy scalar or array
        The task's own per-frame records, stored in the trajectory under their names
        (controller state, energies, distances; see docs/trajectory-format.md).
    step_time_s : float
        Wall time the loop spent on this frame (s); 0 for a start frame.
    """

    time: float
    positions: np.ndarray
    length_rates: np.ndarray | None = None
    contacts: np.ndarray | None = None
    rolled: bool = False
    records: dict[str, Any] = field(default_factory=dict)
    step_time_s: float = 0.0


@dataclass
class Stop:
    """Why a task ended: a reason (``completed``, ``max_steps``, ``infeasible``,
    ``converged``, ``iteration_limit``, ``interrupted``, ``error``, ...) and details
    for ``summary.json``."""

    reason: str
    details: dict[str, Any]
