"""Physics: replay any larkit trajectory in MuJoCo and certify that it really happens.

* :func:`to_mjcf` builds the MuJoCo model (``larkit.sim.mjcf``);
* :func:`simulate` replays a trajectory's lengths and writes ``simulated.npz``,
  ``physics.json`` and a figure (``larkit.sim.run``);
* :func:`larkit.sim.statics_check.held_forces` holds a configuration still and reads
  the settled tendon and contact forces.

MuJoCo is imported only when a model is built, so this package imports without it.
See ``docs/dynamics.md``.
"""

from __future__ import annotations

from .metrics import MetricOptions
from .mjcf import SimParams, to_mjcf
from .run import SimulateOptions, simulate

__all__ = ["MetricOptions", "SimParams", "SimulateOptions", "simulate", "to_mjcf"]
