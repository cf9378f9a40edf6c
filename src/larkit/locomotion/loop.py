"""The locomotion loop as a generator of frames (paper section IV): no files, no figures, no checker.

:func:`steps` continues from a :class:`LoopState` (the start, or the last frame of a saved
run) and yields one :class:`~larkit.frames.Frame` per step; its return value is the
:class:`~larkit.frames.Stop`. The loop's whole state is stored with every frame (the
``ctl_*`` records, see :func:`frame_state`), so a run resumed from its last saved frame
continues exactly as the uninterrupted run would have.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..frames import Frame, Stop
from .contacts import contact_vertices
from .controller import Controller, clearance_at, contact_mask
from .recovery import RecoveryState

__all__ = ["STATE_KEYS", "LoopState", "frame_state", "owed_rolls", "sigma_at", "start_frame", "steps"]

#: Per-frame records the loop needs to go on from a frame.
STATE_KEYS = ("ctl_waypoint", "ctl_level", "ctl_left", "ctl_events", "roll_count", "step_level")


@dataclass
class LoopState:
    """Where the loop goes on from: the last frame's positions ``(n, 3)`` (m), time (s),
    step index, current waypoint index and recovery state."""

    positions: np.ndarray
    time: float
    step: int
    waypoint: int
    recovery: RecoveryState
    #: Format 2 (docs/trajectory-format.md): each roll is a frame of its own after the
    #: commanded step's frame; a resumed format-1 run goes on recording as it began.
    rolls_as_frames: bool = True

    @classmethod
    def of(cls, traj: Any) -> LoopState:
        """The state after the last frame of a recorded locomotion trajectory."""
        x = traj.extra
        as_frames = int(getattr(traj, "format_version", 1)) >= 2
        return cls(
            traj.positions[-1].copy(),
            float(traj.time[-1]),
            traj.n_frames - 1 - (int(np.count_nonzero(traj.rolled)) if as_frames else 0),
            int(x["ctl_waypoint"][-1]),
            RecoveryState(int(x["ctl_level"][-1]), int(x["ctl_left"][-1]), int(x["ctl_events"][-1])),
            as_frames,
        )


def frame_state(waypoint: int, rstate: RecoveryState, rolls: int, level: int, clearance: float) -> dict[str, Any]:
    """The controller state stored with a frame (what the loop needs to go on from it), and
    a lower bound of the smallest clearance over the step into it (left out for a robot
    without two actuators sharing no joint).

    The bound is the step's certified one, tight when actuators come close but loose when
    they are far apart; it is stored as ``clearance_bound``, not ``min_clearance``, so
    that Fig. 5 (``plot_constraint_history``) draws the exact clearance of every frame.
    """
    out: dict[str, Any] = {
        "ctl_waypoint": np.int64(waypoint),
        "ctl_level": np.int64(rstate.level),
        "ctl_left": np.int64(rstate.left),
        "ctl_events": np.int64(rstate.events),
        "roll_count": np.int64(rolls),
        "step_level": np.int64(level),
    }
    if math.isfinite(clearance):
        out["clearance_bound"] = np.float64(clearance)
    return out


def sigma_record(ctl: Controller, sigmas: tuple[float, float] | None, positions: np.ndarray) -> dict[str, Any]:
    """``sigma_min`` (of H with the frame's own contacts) and ``sigma_rigidity`` (R's
    (3n-6)-th) at a frame, recorded when the run keeps them above ``min_sigma``; computed
    at the frame when ``sigmas`` (the controller's, at the landing) is None."""
    if ctl.options.min_sigma is None:
        return {}
    sH, sR = ctl.frame_sigmas(positions) if sigmas is None else sigmas
    return {"sigma_min": np.float64(sH), "sigma_rigidity": np.float64(sR)}


def _landing_sigmas(rec: Any) -> tuple[float, float] | None:
    return None if rec.sigma_min is None or rec.sigma_rigidity is None else (rec.sigma_min, rec.sigma_rigidity)


def sigma_at(ctl: Controller, positions: np.ndarray) -> float:
    """The smaller of sigma_min(H) (``H = [R; C]``, the contacts of ``positions``) and sigma(R)."""
    return float(min(ctl.frame_sigmas(positions)))


def start_frame(ctl: Controller, start: np.ndarray) -> Frame:
    """Frame 0: the settled start ``(n, 3)`` with its contacts and the initial controller state."""
    robot = ctl.robot
    records = {
        **frame_state(waypoint=0, rstate=RecoveryState(), rolls=0, level=-1, clearance=clearance_at(robot, start)),
        **sigma_record(ctl, None, start),
    }
    return Frame(
        0.0, start, contacts=contact_mask(robot.n_vertices, contact_vertices(start, ctl.terrain)), records=records
    )


def owed_rolls(ctl: Controller, traj: Any) -> tuple[Frame, ...]:
    """Roll frames still owed after the last frame of ``traj``: a format-2 run interrupted
    between a commanded step's frame and its roll frames records these first on resume,
    so it ends as the uninterrupted run does."""
    if int(getattr(traj, "format_version", 1)) < 2 or traj.n_frames < 2 or traj.rolled[-1]:
        return ()
    poses = ctl.pending_roll(traj.positions[-1])
    if not poses:
        return ()
    x = traj.extra
    rstate = RecoveryState(int(x["ctl_level"][-1]), int(x["ctl_left"][-1]), int(x["ctl_events"][-1]))
    clearance = float(x["clearance_bound"][-1]) if "clearance_bound" in x else math.inf
    t, wp = float(traj.time[-1]), int(x["ctl_waypoint"][-1])
    return tuple(_roll_frame(ctl, t, p, wp, rstate, clearance, None, None) for p in poses)


def _roll_frame(
    ctl: Controller,
    t: float,
    p: np.ndarray,
    wp: int,
    rstate: RecoveryState,
    clearance: float,
    sigmas: tuple[float, float] | None,
    contacts: np.ndarray | None,
) -> Frame:
    """One roll's frame: the rigid rotation's end, no commanded rates, roll_count 1."""
    records = {
        **frame_state(waypoint=wp, rstate=rstate, rolls=1, level=-1, clearance=clearance),
        **sigma_record(ctl, sigmas, p),
    }
    c = contact_vertices(p, ctl.terrain) if contacts is None else contacts
    return Frame(t, p, contacts=contact_mask(len(p), c), rolled=True, records=records)


def steps(ctl: Controller, state: LoopState, owed: tuple[Frame, ...] = ()) -> Generator[Frame, None, Stop]:
    """Step from ``state`` until the run stops; yield each new frame, return the Stop.

    A step that ends with the centre of mass outside the support polygon yields the
    commanded step's frame, then one frame per roll (``rolled`` true, lengths unchanged).
    ``owed``: roll frames to yield first (:func:`owed_rolls`, on resume). The caller sets
    the locked length of a faulty actuator first (:meth:`Controller.restore_fault`, from
    the frames so far).
    """
    pos, t, k, wp, rstate = state.positions, state.time, state.step, state.waypoint, state.recovery
    for frame in owed:
        pos = frame.positions
        yield frame
    W = len(ctl.path.waypoints)
    while True:
        wp = ctl.next_waypoint(pos, wp)
        if wp == W:
            return Stop("completed", {"time": t, "waypoints_reached": W})
        if k >= ctl.options.max_steps:
            return Stop("max_steps", {"time": t, "waypoints_reached": wp, "max_steps": ctl.options.max_steps})
        rec, rstate, stop = ctl.step(pos, t, wp, rstate)
        if rec is None:
            assert stop is not None
            stop.details["waypoints_reached"] = wp
            stop.details["step"] = k
            return Stop(stop.reason, stop.details)
        k += 1
        pos, t = rec.positions, rec.time
        if state.rolls_as_frames and rec.commanded is not None:
            p0 = rec.commanded
            records = {
                **frame_state(waypoint=wp, rstate=rstate, rolls=0, level=rec.level, clearance=rec.min_clearance),
                **sigma_record(ctl, None, p0),
            }
            c0 = contact_mask(len(p0), contact_vertices(p0, ctl.terrain))
            yield Frame(t, p0, length_rates=rec.L_dot, contacts=c0, records=records, step_time_s=rec.step_time_s)
            last = len(rec.roll_frames) - 1
            for i, p in enumerate(rec.roll_frames):
                at_landing = i == last
                contacts = rec.contacts if at_landing else None
                sig = _landing_sigmas(rec) if at_landing else None
                yield _roll_frame(ctl, t, p, wp, rstate, rec.min_clearance, sig, contacts)
            continue
        records = {
            **frame_state(waypoint=wp, rstate=rstate, rolls=rec.n_rolls, level=rec.level, clearance=rec.min_clearance),
            **sigma_record(ctl, _landing_sigmas(rec), pos),
        }
        yield Frame(
            t,
            pos,
            length_rates=rec.L_dot,
            contacts=contact_mask(len(pos), rec.contacts),
            rolled=rec.n_rolls > 0,
            records=records,
            step_time_s=rec.step_time_s,
        )
