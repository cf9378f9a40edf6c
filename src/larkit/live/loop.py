"""The live control loop: one thread stepping the engine at a fixed rate.

The loop steps the :class:`~larkit.live.engine.Engine` once per period (``1 / rate_hz``
seconds of wall time): steps start on a grid of one period. A step that ends past its slot
restarts the grid from that moment, so the next step starts at once and the one after it
a period later: there is no catching up, steps never queue, the loop simply runs slower. Commands from the
browser and the API change the engine's state under a lock that is held for one step at
most, so a command waits at most one step and the latest command wins (nothing is queued).

After every step the loop publishes a :meth:`LiveLoop.state` snapshot (what
``GET /api/state`` returns) and calls the listeners (the browser scene). A recording
appends every moved frame to a :class:`~larkit.trajectory.TrajectoryWriter`, which
rewrites the file at least every second, so a crash or Ctrl-C loses at most that; the
session's commands go line by line to ``events.csv``; :meth:`LiveLoop.record_stop` (also
called by :meth:`LiveLoop.stop`) closes the trajectory and writes the actuator commands
as CSV with :func:`larkit.outputs.export.export_commands`.
"""

from __future__ import annotations

import csv
import json
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .engine import Engine, Frame

__all__ = ["LiveLoop", "closest_constraint"]

#: The readout thread spends at most about this fraction of the wall time on each of the
#: two costly readouts (the closest constraint; sigma_min, a sparse factorisation): after
#: one took ``c`` seconds it waits ``c / _READOUT_SHARE`` before the next.
_READOUT_SHARE = 0.05
#: ... and never refreshes them more often than this (s).
_READOUT_MIN_INTERVAL_S = 0.1


def closest_constraint(
    robot: Any, positions: np.ndarray, terrain: object | None = None, obstacles: tuple[Any, ...] = ()
) -> tuple[str, float]:
    """The constraint nearest its limit and its margin ``g`` (m, rad for angles).

    A vertex resting on the ground is held there by the contact rows (eq. 6), not limited
    by the ground, so ground constraints within ``TOL.contact_atol`` are left out. The
    length margins are cheap and bound the answer, so only the pairs closer than the
    smallest of them go through the clearance broad phase.
    """
    from ..constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
    from ..kinematics import lengths
    from ..tolerances import TOL

    opts = ConstraintOptions(ground=True, terrain=terrain, obstacles=tuple(obstacles))  # type: ignore[arg-type]
    L = lengths(positions, robot.edges)
    bound = float(min(np.min(L - robot.limits.min_length), np.min(robot.limits.max_length - L)))
    for within in (max(bound, 0.0) + 1e-9, math.inf):
        cs = evaluate_constraints(robot, positions, opts, within=within)
        keep = ~((cs.kind == ConstraintKind.GROUND) & (cs.values <= TOL.contact_atol))
        if np.any(keep):
            idx = np.flatnonzero(keep)
            i = int(idx[np.argmin(cs.values[idx])])
            return cs.describe(i), float(cs.values[i])
    return "none", math.inf


def sigma_at(robot: Any, positions: np.ndarray, terrain: object | None = None) -> float:
    """Smallest singular value of ``H = [R; C]`` with the contacts of ``positions`` held."""
    import scipy.sparse as sp

    from ..kinematics import rigidity_matrix
    from ..locomotion.contacts import contact_rows, contact_vertices
    from ..step.sigma import sigma_min

    R = rigidity_matrix(positions, robot.edges)
    C = contact_rows(robot.n_vertices, contact_vertices(positions, terrain))
    return float(sigma_min(sp.vstack([R, C], format="csr"))[0])


class _Recording:
    def __init__(self, folder: Path, engine: Engine) -> None:
        from ..trajectory import TrajectoryWriter

        folder.mkdir(parents=True, exist_ok=False)
        self.folder = folder
        self.terrain = engine.terrain
        static: dict[str, Any] = {}
        if engine.terrain is not None:
            static["terrain"] = engine.terrain
        if engine.scene is not None:  # larkit check then checks the obstacles too
            static["scene"] = engine.scene
        self.writer = TrajectoryWriter(folder / "trajectory.npz", engine.robot, task="live", static=static)
        self.writer.append(engine.time, engine.positions, contacts=_contacts(engine))
        self._events = open(folder / "events.csv", "w", newline="")
        self._csv = csv.writer(self._events)
        self._csv.writerow(["wall_time_s", "robot_time_s", "command", "arguments_json"])
        self._t0 = time.monotonic()

    def event(self, robot_time: float, command: str, args: dict[str, Any]) -> None:
        self._csv.writerow([f"{time.monotonic() - self._t0:.6f}", f"{robot_time:.6f}", command, json.dumps(args)])
        self._events.flush()

    def append(self, frame: Frame) -> None:
        if frame.rolled and "commanded" in frame.extra:
            # as larkit locomote records it: the commanded step's end, then each roll its own
            # frame at the same time, lengths unchanged (larkit check checks each roll)
            from ..locomotion.contacts import contact_vertices

            p0 = frame.extra["commanded"]
            c0 = np.zeros(len(p0), dtype=bool)
            c0[contact_vertices(p0, self.terrain)] = True
            self.writer.append(frame.time, p0, length_rates=frame.L_dot, contacts=c0, rolled=False)
            still = np.zeros_like(frame.L_dot)
            for p in frame.extra["roll_frames"][:-1]:
                c = np.zeros(len(p), dtype=bool)
                c[contact_vertices(p, self.terrain)] = True
                self.writer.append(frame.time, p, length_rates=still, contacts=c, rolled=True)
            self.writer.append(frame.time, frame.positions, length_rates=still, contacts=frame.contacts, rolled=True)
            return
        self.writer.append(
            frame.time, frame.positions, length_rates=frame.L_dot, contacts=frame.contacts, rolled=frame.rolled
        )

    def close(self) -> Path:
        from ..outputs.export import export_commands

        traj = self.writer.close()
        self._events.close()
        export_commands(traj, self.folder / "commands.csv")
        return self.folder / "trajectory.npz"


def _contacts(engine: Engine) -> np.ndarray:
    from ..locomotion.contacts import contact_vertices

    mask = np.zeros(engine.robot.n_vertices, dtype=bool)
    mask[contact_vertices(engine.positions, engine.terrain)] = True
    return mask


class LiveLoop:
    """The engine stepped on its own thread at ``rate_hz``.

    Parameters
    ----------
    engine : Engine
    rate_hz : float
        Target step rate (steps per second of wall time).
    record_dir : path
        Where recordings go, one folder ``live-NNN`` each.
    """

    def __init__(self, engine: Engine, rate_hz: float = 30.0, record_dir: str | Path = "live-recordings") -> None:
        if not (math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
            raise InputError(f"--rate: must be a number in (0, 1000] Hz, got {rate_hz!r}")
        self.engine = engine
        self.period = 1.0 / rate_hz
        self.record_dir = Path(record_dir)
        self.lock = threading.RLock()
        self.listeners: list[Callable[[LiveLoop, Frame], None]] = []
        self._stop = threading.Event()
        self._resume = threading.Event()
        self._resume.set()
        self._thread: threading.Thread | None = None
        self._recording: _Recording | None = None
        self._steps = 0
        self._rolls = 0
        self._step_time_ms = 0.0
        self._status = "starting"
        self._sigma = math.nan
        self._closest = ("none", math.inf)
        self._rate = 0.0
        self._energy: float | None = None
        self._goal_changed_at: float | None = None
        self._latency_ms: float | None = None
        self._state: dict[str, Any] = {}
        self._changed = threading.Condition()
        with self.lock:
            self._publish(None)

    # ---- threads ----
    def start(self) -> LiveLoop:
        self._thread = threading.Thread(target=self._run, name="larkit-live-loop", daemon=True)
        self._readouts = threading.Thread(target=self._run_readouts, name="larkit-live-readouts", daemon=True)
        self._thread.start()
        self._readouts.start()
        return self

    def _run_readouts(self) -> None:
        """The costly readouts on their own thread, on a snapshot of the positions, so a
        slow one (sigma_min of a 1k-actuator H can take seconds on a loaded machine) never
        stalls the loop."""
        robot, terrain = self.engine.robot, self.engine.terrain
        due = {"closest": 0.0, "sigma": 0.0}
        while not self._stop.is_set():
            with self.lock:
                pos = self.engine.positions.copy()
            for name in ("closest", "sigma"):
                if time.perf_counter() < due[name]:
                    continue
                t0 = time.perf_counter()
                if name == "closest":
                    value: Any = closest_constraint(robot, pos, terrain, self.engine.obstacles)
                else:
                    value = sigma_at(robot, pos, terrain)
                cost = time.perf_counter() - t0
                due[name] = t0 + max(_READOUT_MIN_INTERVAL_S, cost / _READOUT_SHARE)
                with self.lock:
                    if name == "closest":
                        self._closest = value
                    else:
                        self._sigma = value
            self._stop.wait(_READOUT_MIN_INTERVAL_S)

    def stop(self) -> Path | None:
        """Stop the thread after its current step; save and return a recording in progress."""
        self._stop.set()
        self._resume.set()
        if self._thread is not None:
            self._thread.join()
            self._readouts.join()
        with self.lock:
            return self._close_recording()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        last_end = None
        next_t = time.perf_counter()
        while not self._stop.is_set():
            if not self._resume.is_set():
                self._resume.wait()
                next_t = time.perf_counter()
                continue
            with self.lock:
                frame = self.engine.step()
                end = time.perf_counter()
                self._after(frame, end)
                if last_end is not None:
                    self._rate = 1.0 / max(end - last_end, 1e-9)
                last_end = end
                self._publish(frame)
            for fn in list(self.listeners):
                fn(self, frame)
            with self._changed:
                self._changed.notify_all()
            # Steps start on a grid of one period; a step that ends past its slot restarts
            # the grid from now: the loop slows down and never catches up with a burst.
            next_t += self.period
            now = time.perf_counter()
            if next_t <= now:
                next_t = now
            else:
                self._stop.wait(next_t - now)

    def _after(self, frame: Frame, end: float) -> None:
        self._steps += 1
        self._step_time_ms = frame.step_time_s * 1e3
        self._status = frame.status
        self._energy = frame.energy
        if frame.moved:
            self._rolls += frame.n_rolls
            if self._goal_changed_at is not None:
                self._latency_ms = (end - self._goal_changed_at) * 1e3
                self._goal_changed_at = None
            if self._recording is not None:
                self._recording.append(frame)
        if frame.sigma_min is not None:
            self._sigma = frame.sigma_min

    def _publish(self, frame: Frame | None) -> None:
        e = self.engine
        com = e.com()
        name, margin = self._closest
        self._state = {
            "time": e.time,
            "positions": e.positions.tolist(),
            "com": com.tolist(),
            "mode": e.mode,
            "paused": not self._resume.is_set(),
            "status": self._status,
            "step_time_ms": self._step_time_ms,
            "loop_rate_hz": self._rate,
            "closest_constraint": name,
            "margin": margin if math.isfinite(margin) else None,
            "goal": e.goal.tolist(),
            "com_error": e.com_error(),
            "rolls": self._rolls,
            "sigma_min": self._sigma if math.isfinite(self._sigma) else None,
            "energy": self._energy,
            "steps": self._steps,
            "goal_latency_ms": self._latency_ms,
            "settings": {
                "cost": e.settings.cost,
                "speed": e.settings.speed,
                "dt": e.settings.dt,
                "recovery": e.settings.recovery,
                "min_sigma": e.settings.floor,
                "force_limits": e.force_limits,
            },
            "recording": None if self._recording is None else str(self._recording.folder),
        }

    def state(self, *, positions: bool = True) -> dict[str, Any]:
        """The latest snapshot (a copy); ``positions`` False leaves out the ``(n, 3)`` list."""
        with self.lock:
            s = dict(self._state)
        if not positions:
            s.pop("positions")
        return s

    def wait_step(self, timeout: float) -> bool:
        """Block until the next step is published (True) or ``timeout`` seconds pass (False)."""
        with self._changed:
            return self._changed.wait(timeout)

    # ---- commands: each validated by the engine; an InputError leaves the loop as it was ----
    def command(self, name: str, fn: Callable[[], Any], args: dict[str, Any]) -> Any:
        with self.lock:
            out = fn()
            if name in ("goal", "velocity"):
                self._goal_changed_at = time.perf_counter()
            if self._recording is not None:
                self._recording.event(self.engine.time, name, args)
            self._publish(None)
            return out

    def pause(self) -> None:
        self._resume.clear()
        with self.lock:
            self._publish(None)

    def resume(self) -> None:
        self._resume.set()
        with self.lock:
            self._publish(None)

    def record_start(self) -> Path:
        with self.lock:
            if self._recording is not None:
                raise InputError(f"already recording to {self._recording.folder}")
            try:
                self.record_dir.mkdir(parents=True, exist_ok=True)
                k = 1 + max(
                    (int(p.name[5:]) for p in self.record_dir.glob("live-[0-9]*") if p.name[5:].isdigit()), default=0
                )
                self._recording = _Recording(self.record_dir / f"live-{k:03d}", self.engine)
            except OSError as exc:
                raise InputError(f"cannot record in {self.record_dir} ({exc.strerror or exc})") from None
            self._publish(None)
            return self._recording.folder

    def record_stop(self) -> Path:
        with self.lock:
            path = self._close_recording()
            if path is None:
                raise InputError("not recording: POST /api/record/start first")
            self._publish(None)
            return path

    def _close_recording(self) -> Path | None:
        rec, self._recording = self._recording, None
        return None if rec is None else rec.close()
