"""Figures of a sweep: each main metric of the task against each swept parameter.

One PNG per metric, one panel per swept parameter that takes more than one value. Every
run is a dot (booleans as 0/1); the line joins the means over the other parameters at
each value. Text values sit at evenly spaced positions in the order of the spec.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .spec import SweepSpec

__all__ = ["plot_metrics"]

_MAX_AUTO_METRICS = 6  # a task without a list of main metrics: its first numeric scalars


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, int | float) and math.isfinite(value):
        return float(value)
    return None


def _metrics(rows: list[dict[str, Any]], spec: SweepSpec) -> list[str]:
    from .table import BASE_COLUMNS

    names = list(spec.info.metrics)
    if not names:
        skip = set(BASE_COLUMNS) | set(spec.swept_keys)
        names = [k for k in (rows[0] if rows else {}) if k not in skip and not k.endswith(("_time_s", "_ms"))]
        names = names[: 4 * _MAX_AUTO_METRICS]
    out = [m for m in names if any(_number(r.get(m)) is not None for r in rows)]
    return out[:_MAX_AUTO_METRICS] if not spec.info.metrics else out


def plot_metrics(rows: list[dict[str, Any]], spec: SweepSpec, folder: Path) -> list[Path]:
    """Write ``folder/<metric>.png`` for each main metric; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r.get("status") in ("ok", "stopped")]
    params = [k for k in (*spec.swept_keys, "seed") if len({repr(r.get(k)) for r in rows}) > 1]
    if not rows or not params:
        return []
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for metric in _metrics(rows, spec):
        fig, axes = plt.subplots(1, len(params), figsize=(3.6 * len(params), 3.0), squeeze=False, sharey=True)
        for ax, param in zip(axes[0], params, strict=True):
            values: list[Any] = []
            for r in rows:
                if r.get(param) not in values:
                    values.append(r.get(param))
            numeric = all(_number(v) is not None and not isinstance(v, bool) for v in values)
            if numeric:
                values.sort()
            pos = {repr(v): (float(v) if numeric else float(i)) for i, v in enumerate(values)}
            xs, ys = [], []
            for r in rows:
                y = _number(r.get(metric))
                if y is not None:
                    xs.append(pos[repr(r.get(param))])
                    ys.append(y)
            ax.plot(xs, ys, "o", alpha=0.5, color="tab:blue")
            means = []
            for v in values:
                got = [y for x, y in zip(xs, ys, strict=True) if x == pos[repr(v)]]
                means.append(sum(got) / len(got) if got else math.nan)
            ax.plot([pos[repr(v)] for v in values], means, "-", color="tab:orange", label="mean")
            if not numeric:
                ax.set_xticks([pos[repr(v)] for v in values], [str(v) for v in values], rotation=20)
            ax.set_xlabel(param)
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(metric)
        axes[0][0].legend(fontsize="small")
        fig.suptitle(f"{spec.task}: {metric} ({len(rows)} runs)", fontsize="medium")
        fig.tight_layout()
        path = folder / f"{metric}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written
