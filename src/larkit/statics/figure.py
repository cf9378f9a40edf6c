"""The forces figure of ``larkit forces``: force history against limits, friction against mu."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .history import ForceHistory

__all__ = ["plot_force_history"]


def plot_force_history(hist: ForceHistory, time: np.ndarray, out: str | Path, *, n_actuators: int = 5) -> Path:
    """Two panels: the ``n_actuators`` most loaded actuators' forces (N) over time with the
    compression and tension limits, and the friction needed ``max ||f_t|| / f_n`` against
    ``mu``. Writes ``out`` (.png, .svg or .pdf) and returns its path."""
    from ..outputs._style import LIMIT_STYLE, new_figure, save_figure, style_context

    k = hist.frames
    t = hist.axial_force[:k]
    tt = np.asarray(time[:k])
    lim = hist.robot.limits
    score = np.where(np.isfinite(hist.load_ratio[:k]), hist.load_ratio[:k], 0.0)
    if not np.any(score):
        score = np.nan_to_num(np.abs(t))
    top = np.argsort(-score.max(axis=0, initial=0.0))[:n_actuators]
    fig = new_figure((7.0, 5.2))
    with style_context():
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        for a in top:
            e = hist.robot.edges[a]
            ax1.plot(tt, t[:, a], lw=1.2, label=f"actuator {a} ({e[0]}-{e[1]})")
        if lim.max_tension is not None:
            ax1.axhline(lim.max_tension, **LIMIT_STYLE, label="tension limit")
        if lim.max_compression is not None:
            ax1.axhline(-lim.max_compression, **LIMIT_STYLE, label="compression limit")
        ax1.set_ylabel("axial force (N, tension +)")
        ax1.legend(fontsize=7, loc="best")
        ax1.set_title(f"{hist.robot.name}: the {len(top)} most loaded actuators")
        need = hist.friction_utilisation[:k] * hist.mu
        ax2.plot(tt, need, lw=1.2, label="friction needed  max |f_t| / f_n")
        ax2.axhline(hist.mu, **LIMIT_STYLE, label=f"mu = {hist.mu:g}")
        finite = need[np.isfinite(need)]
        if finite.size and finite.max() > 10 * hist.mu:
            ax2.set_yscale("log")  # near a pull the demand diverges; keep mu readable
        if np.any(~np.isfinite(need) & hist.rigid[:k]):
            ax2.set_title("missing: frames where a contact pulls (f_n <= 0)", fontsize=8)
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("friction coefficient")
        ax2.legend(fontsize=7, loc="best")
        fig.tight_layout()
    return save_figure(fig, out)
