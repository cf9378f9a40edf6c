"""Recovery from infeasible steps (beyond the paper, which stops there: section IV-D).

The paper's greedy controller has no persistent feasibility: with the least-rate cost
(eq. 14) the robot reaches a configuration where no motion matches the commanded centre
of mass velocity without violating a constraint. Recovery is a ladder of fallbacks tried
in order within the same step, from the current level up:

====== ========================================= ============ ============ ========
level  objective                                 CoM speed    CoM rows     margin
====== ========================================= ============ ============ ========
0      the chosen cost                           1            yes          default
1      formation (eq. 17, mean nominal length)   1/2          yes          default
2      formation                                 1/4          yes          default
3      back to the nominal shape (Tracking of    0 (held)     yes          default
       eq. 15 toward every actuator's initial
       length)
4      back to the nominal shape                 0 (held)     yes          1e-5 m
5      back to the nominal shape                 free         no           1e-5 m
====== ========================================= ============ ============ ========

Levels 4 and 5 shrink the motion step's safety margin (``TOL.step_margin``, 1e-4 m) to
1e-5 m: when several constraints already sit inside the margin band the margin form of
eq. 12 cannot be met and the step may not converge, while a smaller margin lets it move
away from them (still ten times the checker's tolerance).

The first level whose step is feasible is taken and held for :data:`HOLD_STEPS` steps,
then the level decays one rung at a time back to 0. Without recovery only level 0 is
tried and an infeasible step ends the run. The state is three integers, stored with every
frame of the trajectory so a resumed run continues exactly.

With the sound guard on (``min_sigma``) the controller climbs the guarded ladder of
:mod:`larkit.locomotion.sound_recovery` instead: these levels with a rung that raises
sigma inserted at 3 (the levels 3-5 above become 4-6).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..tolerances import TOL

__all__ = ["HOLD_STEPS", "LEVELS", "Attempt", "RecoveryState", "after_step", "attempts"]


@dataclass(frozen=True)
class Attempt:
    """One way to take a step.

    Attributes
    ----------
    level : int
    objective : str
        ``"cost"`` (the run's chosen cost), ``"formation"`` or ``"nominal"`` (Tracking
        toward the initial lengths).
    speed_scale : float
        Multiplies the commanded centre of mass speed.
    hold_com : bool
        Whether the centre of mass rows ``M_xy x_dot = v`` are imposed.
    margin : float or None
        The motion step's margin (m); ``None``: its default.
    """

    level: int
    objective: str
    speed_scale: float
    hold_com: bool
    margin: float | None = None


LEVELS: tuple[Attempt, ...] = (
    Attempt(0, "cost", 1.0, True),
    Attempt(1, "formation", 0.5, True),
    Attempt(2, "formation", 0.25, True),
    Attempt(3, "nominal", 0.0, True),
    Attempt(4, "nominal", 0.0, True, TOL.recovery_margin),
    Attempt(5, "nominal", 0.0, False, TOL.recovery_margin),
)

#: Steps a recovery level is held before decaying one rung (levels 1..5).
HOLD_STEPS: tuple[int, ...] = (0, 30, 30, 10, 10, 5)


@dataclass(frozen=True)
class RecoveryState:
    """Where the ladder stands.

    Attributes
    ----------
    level : int
        Current rung (0: normal operation).
    left : int
        Steps left at this rung before it decays.
    events : int
        Number of recoveries so far (a step that needed a higher rung than the current one).
    """

    level: int = 0
    left: int = 0
    events: int = 0


def attempts(state: RecoveryState, enabled: bool, levels: tuple[Attempt, ...] = LEVELS) -> tuple[Attempt, ...]:
    """The attempts to try for the next step, in order (``levels``: the ladder; the
    guarded one is :data:`larkit.locomotion.sound_recovery.SOUND_LEVELS`)."""
    if not enabled:
        return levels[:1]
    return levels[state.level :]


def after_step(state: RecoveryState, taken: Attempt, holds: tuple[int, ...] = HOLD_STEPS) -> RecoveryState:
    """The state after a feasible step taken with ``taken`` (``holds``: the ladder's hold steps)."""
    if taken.level > state.level:
        return RecoveryState(taken.level, holds[taken.level], state.events + 1)
    if state.level == 0:
        return state
    left = state.left - 1
    if left > 0:
        return RecoveryState(state.level, left, state.events)
    level = state.level - 1
    return RecoveryState(level, holds[level], state.events)
