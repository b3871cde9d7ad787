"""Independent tasks on Dask: submit them all, receive their outcomes as they complete.

The default cluster is an embedded ``distributed.LocalCluster`` of worker processes bound to
127.0.0.1, one single-threaded worker per core; ``scheduler="tcp://host:port"`` connects to an
existing cluster instead (``dask scheduler`` + ``dask worker``, dask-jobqueue, dask-kubernetes).
A worker lost mid-task has its task retried by Dask on another worker; a task that has been running
on ``allowed_failures + 1`` workers that died comes back as a failed outcome (Dask's ``KilledWorker``),
never retried forever. For an embedded cluster ``allowed_failures`` sets
``distributed.scheduler.allowed-failures``; an external scheduler uses its own configuration
(e.g. ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=2 dask scheduler``).

The task functions themselves should catch their own errors and return them as values: an outcome's
``error`` is only for what happened to the task from outside (workers killed, task lost).
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any


class ExecutorError(ValueError):
    """A cluster that cannot be had: a bad worker count or a scheduler that does not answer."""


@dataclass(frozen=True)
class Outcome:
    """One task's end: ``value`` is what the function returned, ``error`` a one-line reason when the
    executor could not get a value (then ``value`` is None)."""

    key: str
    value: Any
    error: str | None


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Executor:
    """A Dask client over an embedded LocalCluster (``scheduler=None``) or an existing cluster.

    Use as a context manager; ``run(fn, tasks)`` yields an :class:`Outcome` per task as each one
    completes, in completion order.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 allowed_failures: int = 2) -> None:
        import dask
        from distributed import Client, LocalCluster

        if workers is not None and workers < 1:
            raise ExecutorError(f"workers = {workers!r}: must be an integer ≥ 1")
        if allowed_failures < 0:
            raise ExecutorError(f"allowed_failures = {allowed_failures!r}: must be an integer ≥ 0")
        self.cluster = None
        if scheduler is None:
            with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures}):
                self.cluster = LocalCluster(n_workers=workers or default_workers(),
                                            threads_per_worker=1, processes=True, host="127.0.0.1",
                                            dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise ExecutorError(f"--scheduler {scheduler!r}: cannot connect ({exc})") from None
        self.address: str = self.client.scheduler.address

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect; an embedded cluster is shut down with its workers."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    @property
    def n_workers(self) -> int:
        """Workers connected to the scheduler now."""
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def run(self, fn: Callable[..., Any], tasks: Mapping[str, tuple]) -> Iterator[Outcome]:
        """Submit ``fn(*args)`` for every ``key → args`` and yield outcomes as they complete."""
        from distributed import as_completed

        prefix = uuid.uuid4().hex[:8]
        futures = [self.client.submit(fn, *args, key=f"{key}-{prefix}", pure=False)
                   for key, args in tasks.items()]
        names = dict(zip((f.key for f in futures), tasks))
        for fut in as_completed(futures):
            key = names[fut.key]
            if fut.status == "finished":
                yield Outcome(key, fut.result(), None)
            else:
                yield Outcome(key, None, self._reason(fut))

    @staticmethod
    def _reason(fut: Any) -> str:
        from distributed import KilledWorker

        if fut.status == "cancelled":
            return "cancelled (the scheduler lost the task)"
        exc = fut.exception()
        if isinstance(exc, KilledWorker):
            return ("killed the workers that ran it (distributed.scheduler.allowed-failures "
                    "exceeded): the task crashes its process (memory? a native fault?)")
        text = str(exc).strip().splitlines()
        return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
