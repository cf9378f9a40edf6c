"""Physics metrics of a replay: does the simulated robot do what the plan says?

Every metric compares the planned trajectory with the simulated one frame by frame (a
planned frame ``k`` at plan time ``t_k`` against the simulated robot at ``t_k / F``)
and is defined in ``docs/dynamics.md``:

* CoM error: ``|c_sim - c_plan|`` (m), the largest over the planned frames (against the
  nearest simulated CoM within ``lag_s``) and the one after settling against the plan's
  last frame;
* support sets: the vertices within ``contact_tol_m`` of the ground; a set spanning no
  area (an edge the robot tips over) keeps the previous one; a set is named by the
  planned support within ``lag_s`` that equals or contains it; the sequence of distinct
  sets, after dropping sets held for less than ``dwell_s`` of simulated time (a bounce
  is not a roll), is compared with the plan's;
* slip: the largest horizontal distance a vertex moves while it stays in contact;
* quasi-static index: the largest kinetic energy over the scale ``M g dz`` of the
  planned potential-energy change (``dz`` the range of the planned CoM height, at least
  1 mm): about 0 for a slow morph, of order 1 where a plan's motion or a roll is fast;
* tendon forces, per actuator, against ``max_tension`` / ``max_compression`` when the
  robot's limits have them;
* clearance: the smallest distance between two actuators without a shared joint, minus
  the diameter, from the simulated positions (tendons pass through each other in MuJoCo).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["MetricOptions", "compress_supports", "physics_metrics", "slip_per_frame", "support_sets"]


@dataclass(frozen=True)
class MetricOptions:
    """Thresholds of the verdict (m, s).

    Attributes
    ----------
    com_tol_m : float or None
        A CoM error above this means "diverges"; None: a tenth of the median planned
        actuator length (0.1 m for the unit-edge built-in robots).
    contact_tol_m : float
        A vertex within this height of the ground is in contact: 2 mm, above the sag of
        a held robot (< 0.1 mm at the default stiffness) and the contact penetration
        (< 0.1 mm), below any lift a roll makes.
    dwell_s : float
        A simulated support set held for less than this (simulated time) is a bounce.
    lag_s : float
        A simulated support set that the plan has within this time (simulated) of the
        frame still matches: a physical roll takes time, the planned one none (a slow
        tip over an edge was measured to take 1.2 s on the octahedron's S). The CoM
        error of a planned frame is likewise its distance to the nearest simulated CoM
        within ``lag_s``; ``com_error_aligned_max_m`` is the error at the same instant.
    min_area_m2 : float
        Contacts spanning less area than this (one, two, collinear) are a robot tipping
        over them: no support set of their own (see :func:`stable_supports`).
    """

    com_tol_m: float | None = None
    contact_tol_m: float = 2e-3
    dwell_s: float = 0.25
    lag_s: float = 2.0
    min_area_m2: float = 1e-3


def support_sets(heights: np.ndarray, tol: float) -> list[frozenset[int]]:
    """Per frame, the set of vertices within ``tol`` of the ground; ``heights`` (T, n)."""
    return [frozenset(np.flatnonzero(h <= tol).tolist()) for h in heights]


def _area2(points: np.ndarray) -> float:
    """Twice the area of the convex hull of 2-D points (0 for fewer than 3 or collinear)."""
    if len(points) < 3:
        return 0.0
    from scipy.spatial import ConvexHull, QhullError

    try:
        return 2.0 * float(ConvexHull(points).volume)
    except QhullError:
        return 0.0


def stable_supports(sets: list[frozenset[int]], positions: np.ndarray, min_area_m2: float) -> list[frozenset[int]]:
    """``sets`` with every set whose contacts span less than ``min_area_m2`` (one or two
    contacts, or a line: the robot is tipping about them, mid-roll) replaced by the last
    set that spans an area: a roll is counted when the robot lands, not while it tips."""
    out: list[frozenset[int]] = []
    for k, s in enumerate(sets):
        idx = sorted(s)
        if 0.5 * _area2(positions[k, idx, :2]) >= min_area_m2 or not out:
            out.append(s)
        else:
            out.append(out[-1])
    return out


def compress_supports(
    sets: list[frozenset[int]], times: np.ndarray, dwell_s: float
) -> list[tuple[int, frozenset[int]]]:
    """The distinct successive support sets held for at least ``dwell_s``, as (first frame, set)."""
    runs: list[list[Any]] = []  # [first frame, last frame, set]
    for k, s in enumerate(sets):
        if runs and runs[-1][2] == s:
            runs[-1][1] = k
        else:
            runs.append([k, k, s])
    out: list[tuple[int, frozenset[int]]] = []
    for i, (a, b, s) in enumerate(runs):
        end = times[runs[i + 1][0]] if i + 1 < len(runs) else times[b]
        last = i + 1 == len(runs)
        if (end - times[a] >= dwell_s or last or i == 0) and (not out or out[-1][1] != s):
            out.append((a, s))
    return out


def slip_per_frame(positions: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Horizontal slide (T, n), m, of every vertex since its current contact began (0 when not in contact)."""
    T, n = contact.shape
    out = np.zeros((T, n))
    anchor = positions[0, :, :2].copy()
    for k in range(T):
        start = contact[k] & ~(contact[k - 1] if k > 0 else np.zeros(n, dtype=bool))
        anchor[start] = positions[k, start, :2]
        d = np.linalg.norm(positions[k, :, :2] - anchor, axis=1)
        out[k] = np.where(contact[k], d, 0.0)
    return out


def physics_metrics(
    *,
    plan_positions: np.ndarray,
    plan_time: np.ndarray,
    plan_contacts: np.ndarray,
    plan_rolls: int,
    sim_positions: np.ndarray,
    sim_time: np.ndarray,
    sim_plan_frame: np.ndarray,
    sim_heights: np.ndarray,
    plan_heights_sim: np.ndarray | None,
    tension: np.ndarray,
    kinetic_energy_max: np.ndarray,
    masses: np.ndarray,
    edges: np.ndarray,
    limits: Any,
    min_clearance_m: float | None,
    speed_factor: float,
    gravity: float,
    options: MetricOptions | None = None,
) -> dict[str, Any]:
    """The physics certificate (the keys of ``physics.json`` but ``sim_time_s`` and ``wall_time_s``).

    Parameters
    ----------
    plan_positions : (T, n, 3); plan_time : (T,); plan_contacts : (T, n) bool
    plan_rolls : int
    sim_positions : (S, n, 3); sim_time : (S,) simulated s
    sim_plan_frame : (S,) int, the planned frame recorded, -1 while settling
    sim_heights : (S, n), m above the ground
    tension : (S, m), N; kinetic_energy_max : (S,), J
    masses : (n,) lumped joint masses, kg
    """
    opts = options or MetricOptions()
    M = masses / masses.sum()
    c_plan = np.einsum("tnk,n->tk", plan_positions, M)
    c_sim = np.einsum("tnk,n->tk", sim_positions, M)
    rec = np.flatnonzero(sim_plan_frame >= 0)
    planned_frames = sim_plan_frame[rec]
    aligned = np.linalg.norm(c_sim[rec] - c_plan[planned_frames], axis=1)
    err = aligned.copy()
    for i, k in enumerate(planned_frames):  # the nearest simulated CoM within lag_s of the frame's time
        near = np.abs(sim_time - sim_time[rec[i]]) <= opts.lag_s
        err[i] = float(np.min(np.linalg.norm(c_sim[near] - c_plan[k], axis=1)))
    final = float(np.linalg.norm(c_sim[-1] - c_plan[-1]))
    L0 = np.linalg.norm(plan_positions[0, edges[:, 0]] - plan_positions[0, edges[:, 1]], axis=1)
    com_tol = opts.com_tol_m if opts.com_tol_m is not None else 0.1 * float(np.median(L0))

    # support sequences
    sim_sets = stable_supports(support_sets(sim_heights, opts.contact_tol_m), sim_positions, opts.min_area_m2)
    plan_sets = [frozenset(np.flatnonzero(c).tolist()) for c in plan_contacts]
    plan_seq = compress_supports(plan_sets, plan_time / speed_factor, 0.0)
    dt_plan = float(np.median(np.diff(plan_time))) if len(plan_time) > 1 else 1.0
    w = math.ceil(opts.lag_s * speed_factor / max(dt_plan, 1e-12))
    # Each simulated set is named by the planned face it rests on: a planned set within the
    # lag window that equals it or contains it (a face of many joints whose lightly loaded
    # joints rise a few mm as the truss deforms is still that face). None: no planned face.
    frame_of = np.where(sim_plan_frame >= 0, sim_plan_frame, len(plan_sets) - 1)
    named: list[frozenset[int]] = []
    matched = np.ones(len(sim_sets), dtype=bool)
    for j, sset in enumerate(sim_sets):
        k = int(frame_of[j])
        lo, hi = max(0, k - w), min(len(plan_sets), k + w + 1)
        window = sorted(range(lo, hi), key=lambda q: abs(q - k))
        face = next((plan_sets[q] for q in window if plan_sets[q] == sset), None)
        if face is None:
            face = next((plan_sets[q] for q in window if sset <= plan_sets[q]), None)
        matched[j] = face is not None
        named.append(face if face is not None else sset)
    sim_seq = compress_supports(named, sim_time, opts.dwell_s)
    first_diff = None
    for jj in np.flatnonzero(~matched).tolist():
        if _persists(named, jj, sim_time, opts.dwell_s):
            first_diff = int(frame_of[jj])
            break
    seq_match = [s for _, s in plan_seq] == [s for _, s in sim_seq] and first_diff is None
    contact = sim_heights <= opts.contact_tol_m
    slip = slip_per_frame(sim_positions, contact)
    max_slip = float(slip.max()) if slip.size else 0.0

    total_mass = float(masses.sum())
    dz = float(np.ptp(c_plan[:, 2])) if len(c_plan) else 0.0
    pe_scale = total_mass * gravity * max(dz, 1e-3)
    qsi = float(kinetic_energy_max.max()) / pe_scale

    t_max = tension.max(axis=0)
    c_max = (-tension).max(axis=0)
    max_t = getattr(limits, "max_tension", None)
    max_c = getattr(limits, "max_compression", None)
    over: list[int] = []
    if max_t is not None:
        over += np.flatnonzero(t_max > max_t).tolist()
    if max_c is not None:
        over += np.flatnonzero(c_max > max_c).tolist()
    j = int(np.argmax(np.abs(tension).max(axis=0)))
    forces = {
        "max_N": float(np.abs(tension).max()),
        "actuator": j,
        "tension_max_N": [float(v) for v in t_max],
        "compression_max_N": [float(v) for v in c_max],
        "max_tension_limit_N": None if max_t is None else float(max_t),
        "max_compression_limit_N": None if max_c is None else float(max_c),
        "actuators_over_limit": sorted(set(over)),
    }

    reasons = []
    k_first = None
    k_err = int(np.argmax(err)) if err.size else 0
    if err.size and err[k_err] > com_tol:
        k_first = int(planned_frames[int(np.flatnonzero(err > com_tol)[0])])
        reasons.append(
            f"CoM error {err[k_err]:.3f} m at frame {int(planned_frames[k_err])} exceeds {com_tol:.3f} m "
            f"(first at frame {k_first})"
        )
    if final > com_tol:
        reasons.append(f"settled CoM {final:.3f} m from the plan's last (tolerance {com_tol:.3f} m)")
    if not seq_match:
        where = f" from frame {first_diff}" if first_diff is not None else ""
        reasons.append(
            f"support sequence differs{where}: {len(plan_seq) - 1} planned rolls, {len(sim_seq) - 1} simulated"
        )
    if over:
        reasons.append(f"{len(set(over))} actuators exceed their force limits")
    verdict = "follows" if not reasons else "diverges"
    return {
        "verdict": verdict,
        "reason": "; ".join(reasons) if reasons else f"CoM within {com_tol:.3f} m and the same support sequence",
        "speed_factor": speed_factor,
        "com_error_max_m": float(err.max()) if err.size else 0.0,
        "com_error_max_frame": int(planned_frames[k_err]) if err.size else 0,
        "com_error_final_m": final,
        "com_error_aligned_max_m": float(aligned.max()) if aligned.size else 0.0,
        "com_tol_m": com_tol,
        "followed_until_frame": _until(k_first, first_diff),
        "rolls_planned": int(plan_rolls),
        "rolls_simulated": len(sim_seq) - 1,
        "roll_sequence_match": {
            "match": bool(seq_match),
            "first_difference_frame": first_diff,
            "planned": [{"frame": int(k), "support": sorted(s)} for k, s in plan_seq],
            "simulated": [
                {"frame": int(sim_plan_frame[k]), "time_s": float(sim_time[k]), "support": sorted(s)}
                for k, s in sim_seq
            ],
        },
        "max_slip_m": max_slip,
        "quasi_static_index": qsi,
        "kinetic_energy_max_J": float(kinetic_energy_max.max()),
        "potential_energy_scale_J": pe_scale,
        "max_tendon_force_N": forces,
        "min_clearance_m": min_clearance_m,
    }


def _persists(sets: list[frozenset[int]], k: int, times: np.ndarray, dwell_s: float) -> bool:
    """``sets[k]`` is held for at least ``dwell_s`` from frame ``k`` (or until the end)."""
    j = k
    while j + 1 < len(sets) and sets[j + 1] == sets[k]:
        j += 1
    return j + 1 == len(sets) or times[j + 1] - times[k] >= dwell_s


def _until(com_frame: int | None, support_frame: int | None) -> int | None:
    """The first planned frame where the CoM error passes its tolerance or the support differs (None: neither)."""
    frames = [f for f in (com_frame, support_frame) if f is not None]
    return min(frames) if frames else None
