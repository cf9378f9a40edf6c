"""Tasks on Dask distributed: a local cluster or a running scheduler, each task retried once.

This is the one engine of larkit's batch work (sweeps and the demo). A task that raises,
or whose worker dies, is reported to the caller, who records it and decides whether it is
tried again (once); nothing a task does ends the loop. Only an interrupt of the caller
ends it, and the cluster is closed on the way out.
"""

from __future__ import annotations

import contextlib
import logging
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from .worker import _THREADS_ENV

__all__ = ["Attempt", "open_client", "run_tasks"]


@dataclass
class Attempt:
    """The outcome of one attempt of one task.

    Attributes
    ----------
    key : str
        The caller's name for the task.
    number : int
        1 for the first attempt, 2 for the retry.
    value : Any
        What the task returned (None when it raised or its worker died).
    error : str or None
        One line: the exception, or the worker's loss.
    """

    key: str
    number: int
    value: Any
    error: str | None


@contextlib.contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A Dask client on a new local cluster of ``workers`` processes, or on ``scheduler``.

    The local cluster listens on 127.0.0.1 only, has no dashboard, runs one thread per
    worker (one BLAS thread each) and hands a task whose worker died straight back to us
    (``allowed-failures = 0``), so that the caller's single retry is the only one.

    Raises
    ------
    InputError
        ``workers`` below 1, or a scheduler that cannot be reached.
    """
    import dask
    from distributed import Client, LocalCluster

    for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker"):
        logging.getLogger(name).setLevel(logging.ERROR)
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=20)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc.__class__.__name__}: {exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = 1 if workers is None else workers
    if n < 1:
        raise InputError(f"--workers must be at least 1, got {n}")
    # Without a dashboard the scheduler still serves /health on the first free port from
    # 8787, on its own host (127.0.0.1): a taken port is expected, not worth a warning.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=dict(_THREADS_ENV),
        )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def run_tasks(
    client: Any,
    fn: Callable[..., Any],
    tasks: Sequence[tuple[str, tuple[Any, ...]]],
    on_attempt: Callable[[Attempt], bool],
    retries: int = 1,
) -> None:
    """Run ``fn(*args)`` for each ``(key, args)`` on the cluster, as they finish.

    ``on_attempt`` is called in this thread for every attempt as it ends, and returns
    whether the attempt failed (then it is submitted again, at most ``retries`` times).
    An exception inside ``on_attempt`` (or an interrupt) cancels what is left and is raised.
    """
    from distributed import as_completed

    pending: dict[Any, tuple[str, tuple[Any, ...], int]] = {}
    queue = as_completed()

    def submit(key: str, args: tuple[Any, ...], number: int) -> None:
        future = client.submit(fn, *args, key=f"larkit-{key}-{number}-{uuid.uuid4().hex[:8]}", pure=False)
        pending[future] = (key, args, number)
        queue.add(future)

    for key, args in tasks:
        submit(key, args, 1)
    try:
        for future in queue:
            key, args, number = pending.pop(future)
            if future.status == "finished":
                attempt = Attempt(key, number, future.result(), None)
            else:
                exc = future.exception()
                text = f"{exc.__class__.__name__}: {exc}".strip().splitlines()
                attempt = Attempt(key, number, None, text[0] if text else exc.__class__.__name__)
            future.release()
            if on_attempt(attempt) and number <= retries:
                submit(key, args, number + 1)
    finally:
        if pending:
            with contextlib.suppress(Exception):
                client.cancel(list(pending), force=True)
