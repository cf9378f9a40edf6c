"""Shared fixtures: the catalogue of reference robots used across the test suite."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot

CATALOGUE = [
    "tetrahedron",
    "octahedron",
    "braced-cube",
    "fig2-nonrigid",
    "fig2-minimal",
    "fig2-degenerate",
    "fig2-overbraced",
    "pyramid34",
    "octet-2x1x1",
]


@pytest.fixture(params=CATALOGUE)
def catalogue_robot(request: pytest.FixtureRequest) -> Robot:
    return get_robot(request.param)


def random_framework(rng: np.random.Generator, n: int, density: float = 0.6) -> Robot:
    """A connected random framework: a spanning path plus random extra edges."""
    pos = rng.normal(size=(n, 3))
    perm = rng.permutation(n)
    edges = {tuple(sorted((int(perm[i]), int(perm[i + 1])))) for i in range(n - 1)}
    for i in range(n):
        for j in range(i + 1, n):
            if rng.random() < density:
                edges.add((i, j))
    limits = ActuatorLimits(min_length=0.0, max_length=100.0, diameter=0.0)
    return Robot("random", pos, np.array(sorted(edges)), limits)


def start_paused(
    cmd: list[str], marker: Path, at_frame: int, *, only_in: str = "", env: dict[str, str] | None = None, **popen: Any
) -> subprocess.Popen:
    """Start ``cmd`` with the writer's test pause at frame ``at_frame``; return once it is paused.

    The run flushes its ``at_frame``-th frame, writes ``marker`` and waits for a signal
    (``larkit.runio.pause_hook_due``), so the test signals at a known point whatever the
    machine's speed. Raises AssertionError if the process ends before it pauses.
    """
    full_env = {**(env if env is not None else os.environ), "MPLBACKEND": "Agg"}
    full_env.update(
        {
            "LARKIT_TEST_PAUSE_AT": str(at_frame),
            "LARKIT_TEST_PAUSE_IN": only_in,
            "LARKIT_TEST_PAUSE_MARKER": str(marker),
        }
    )
    proc = subprocess.Popen(cmd, env=full_env, **popen)
    while not marker.exists():  # event, not a sleep-and-hope: the marker is written once paused
        if proc.poll() is not None:
            raise AssertionError(
                f"{cmd[:4]} ended (status {proc.returncode}) before its test pause at frame {at_frame}"
            )
        time.sleep(0.02)
    return proc
