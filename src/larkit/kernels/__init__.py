"""Compiled kernels (numba) behind the numpy reference, and the switch between them.

The numpy code in :mod:`larkit.constraints` and :mod:`larkit.step` stays the reference;
the kernels in :mod:`larkit.kernels._segments` and :mod:`larkit.kernels._bounds` compute
the same quantities pair by pair in one compiled loop (no temporaries, no per-call numpy
overhead) and are tested equal to it to 1e-12 on seeded random and hand-made inputs.

The switch: the environment variable ``LARKIT_JIT`` (``1`` selects the kernels when numba
is importable; unset or anything else the numpy reference), read once at import, and
:func:`set_jit` / :func:`use_jit` to change it in a process (tests, benchmarks). This
module imports nothing heavy: numba is imported by the kernel modules, on first use.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["available", "enabled", "set_jit", "use_jit"]


def available() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


# Off by default, by measurement (docs/kernels.md): the kernels make a pyramid34 step about
# 1.2x faster, but loading numba and the cached kernels adds ~1.3 s to every process start,
# more than a short run gains; they pay off on long runs and large robots (LARKIT_JIT=1).
_ENABLED = os.environ.get("LARKIT_JIT", "0").strip() in ("1", "true", "yes", "on") and available()


def enabled() -> bool:
    """Whether the compiled kernels are selected (else the numpy reference)."""
    return _ENABLED


def set_jit(flag: bool) -> bool:
    """Select the kernels (``True``, when numba is available) or the numpy reference.

    Returns the previous setting.
    """
    global _ENABLED
    prev = _ENABLED
    _ENABLED = bool(flag) and available()
    return prev


@contextmanager
def use_jit(flag: bool) -> Iterator[None]:
    """Context manager: :func:`set_jit` for the block, restored after it."""
    prev = set_jit(flag)
    try:
        yield
    finally:
        set_jit(prev)
