"""Parameter sweeps: the runs of a TOML spec as tasks on Dask distributed (see docs/sweeps.md).

Dask is imported only by :mod:`larkit.sweep.engine`, when a sweep or the demo starts.
"""

from __future__ import annotations

__all__ = ["SweepSettings", "load_spec", "run_sweep"]

from .runner import SweepSettings, run_sweep
from .spec import load_spec
