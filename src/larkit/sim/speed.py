"""The quasi-static limit, measured: replay one plan at increasing speed factors.

:func:`speed_sweep` runs :func:`larkit.sim.simulate` at each factor F (0.5, 1, 2, 4, 8,
16, 32 by default) and keeps one row per factor; :func:`following_limit` names the
fastest factor that still follows and the slowest that diverges. Rows are written to
``speed.json`` after every factor, so an interrupted sweep keeps the finished rows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..runio import write_json_atomic
from ..trajectory import Trajectory
from .run import SimulateOptions, simulate

__all__ = ["DEFAULT_FACTORS", "TABLE_HEADER", "following_limit", "plot_speed", "speed_sweep", "table_rows"]

DEFAULT_FACTORS = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


def speed_sweep(
    traj: Trajectory,
    factors: Sequence[float] = DEFAULT_FACTORS,
    out: str | Path | None = None,
    options: SimulateOptions | None = None,
    *,
    label: str = "",
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """One row per speed factor: verdict, CoM errors, rolls, slip, quasi-static index, forces, times.

    With ``out``, each replay writes its folder ``out/F<factor>`` (no figure) and the rows
    so far go to ``out/speed.json``.
    """
    base = options or SimulateOptions(figure=False)
    rows: list[dict[str, Any]] = []
    folder = Path(out) if out is not None else None
    for f in factors:
        r = simulate(
            traj, None if folder is None else folder / f"F{f:g}", replace(base, speed_factor=float(f), figure=False)
        )
        rows.append(
            {
                "robot": label or traj.robot_name,
                "speed_factor": float(f),
                "verdict": r["verdict"],
                "reason": r["reason"],
                "com_error_max_m": r["com_error_max_m"],
                "com_error_final_m": r["com_error_final_m"],
                "com_tol_m": r["com_tol_m"],
                "rolls_planned": r["rolls_planned"],
                "rolls_simulated": r["rolls_simulated"],
                "first_difference_frame": r["roll_sequence_match"]["first_difference_frame"],
                "followed_until_frame": r["followed_until_frame"],
                "frames_planned": r["frames_planned"],
                "max_slip_m": r["max_slip_m"],
                "quasi_static_index": r["quasi_static_index"],
                "max_tendon_force_N": r["max_tendon_force_N"]["max_N"],
                "sim_time_s": r["sim_time_s"],
                "wall_time_s": r["wall_time_s"],
            }
        )
        if folder is not None:
            write_json_atomic(folder / "speed.json", rows)
        if progress is not None:
            progress(f"speed factor {f:g}: {r['verdict']} ({r['wall_time_s']:.1f} s wall)")
    return rows


def following_limit(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The fastest factor that follows before the first that diverges, and that first diverging factor."""
    ordered = sorted(rows, key=lambda r: r["speed_factor"])
    follows, diverges = None, None
    for r in ordered:
        if r["verdict"] == "follows":
            follows = r["speed_factor"]
        else:
            diverges = r["speed_factor"]
            break
    return {"fastest_following": follows, "first_diverging": diverges}


def table_rows(rows: Sequence[dict[str, Any]]) -> list[list[str]]:
    """Rows of the report's table (strings)."""

    def g(v: Any, fmt: str) -> str:
        return "–" if v is None else format(v, fmt)

    return [
        [
            str(r["robot"]),
            f"{r['speed_factor']:g}",
            r["verdict"],
            g(r["com_error_max_m"], ".3f"),
            g(r["com_error_final_m"], ".3f"),
            f"{r['rolls_planned']} / {r['rolls_simulated']}",
            "all" if r["followed_until_frame"] is None else f"{r['followed_until_frame']} / {r['frames_planned']}",
            g(r["max_slip_m"], ".3f"),
            g(r["quasi_static_index"], ".3g"),
            g(r["max_tendon_force_N"], ".0f"),
            g(r["wall_time_s"], ".1f"),
        ]
        for r in rows
    ]


TABLE_HEADER = [
    "robot",
    "speed factor",
    "verdict",
    "CoM error max (m)",
    "CoM error final (m)",
    "rolls planned / simulated",
    "followed until frame",
    "max slip (m)",
    "quasi-static index",
    "max |axial force| (N)",
    "wall (s)",
]


def plot_speed(rows: Sequence[dict[str, Any]], out: str | Path) -> Path:
    """CoM error and quasi-static index against the speed factor, one line per robot; diverging points hollow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for robot in dict.fromkeys(r["robot"] for r in rows):
        rs = sorted((r for r in rows if r["robot"] == robot), key=lambda r: r["speed_factor"])
        F = [r["speed_factor"] for r in rs]
        for a, key in ((ax[0], "com_error_max_m"), (ax[1], "quasi_static_index")):
            (line,) = a.plot(F, [r[key] for r in rs], "-", label=str(robot))
            for r in rs:
                a.plot(
                    r["speed_factor"],
                    r[key],
                    "o",
                    color=line.get_color(),
                    mfc=line.get_color() if r["verdict"] == "follows" else "white",
                )
    if rows:
        ax[0].axhline(rows[0]["com_tol_m"], color="grey", ls=":", label="CoM tolerance")
    for a, ylabel in ((ax[0], "largest CoM error (m)"), (ax[1], "quasi-static index (KE / M g dz)")):
        a.set_xscale("log", base=2)
        a.set_yscale("log")
        a.set_xlabel("speed factor F (plan run F times faster)")
        a.set_ylabel(ylabel)
        a.legend(fontsize=8)
    ax[0].set_title("filled: follows, hollow: diverges")
    fig.tight_layout()
    path = Path(out)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
