"""Where independent jobs run: in this process, a local process pool, or a Dask cluster.

The benchmark runner and windowed tracking hand their independent jobs to one of these.
Each offers ``map_unordered(fn, items)``, yielding ``(item, result)`` pairs as jobs finish;
a job that raises yields its exception as the result, so one failure does not stop the rest.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any

from .errors import MissingDependencyError

__all__ = ["executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor"]


class SerialExecutor:
    """Runs every job in this process, in order (``workers=0``; useful for debugging)."""

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        for item in items:
            try:
                yield item, fn(item)
            except Exception as error:  # noqa: BLE001 - reported to the caller as a result
                yield item, error


class ProcessExecutor:
    """A local :class:`concurrent.futures.ProcessPoolExecutor`."""

    def __init__(self, workers: int):
        self.pool = ProcessPoolExecutor(max_workers=workers)

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        futures = {self.pool.submit(fn, item): item for item in items}
        try:
            for future in as_completed(futures):
                error = future.exception()
                yield futures[future], error if error is not None else future.result()
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class DaskExecutor:
    """A :class:`dask.distributed.Client` on a scheduler address or a new ``LocalCluster``."""

    def __init__(self, scheduler: str, workers: int):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise MissingDependencyError("a Dask scheduler", "dask.distributed", "dask") from None
        if scheduler == "local":
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.WARNING)
            self.client = Client(self.cluster)
        else:
            self.cluster = None
            self.client = Client(scheduler)

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        from dask.distributed import as_completed as dask_completed

        futures = {}
        for item in items:
            futures[self.client.submit(fn, item, pure=False)] = item
        for future in dask_completed(list(futures)):
            error = future.exception()
            yield futures[future], error if error is not None else future.result()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


@contextmanager
def executor(workers: int | None = None, scheduler: str | None = None):
    """The executor for ``workers`` local processes, or for a Dask ``scheduler``.

    ``scheduler="local"`` starts a Dask ``LocalCluster`` of ``workers`` processes; any other
    string is a scheduler address (``tcp://host:8786``). ``workers=0`` runs in-process.
    """
    workers = (os.cpu_count() or 1) if workers is None else workers
    if scheduler:
        chosen = DaskExecutor(scheduler, max(workers, 1))
    elif workers == 0:
        chosen = SerialExecutor()
    else:
        chosen = ProcessExecutor(workers)
    try:
        yield chosen
    finally:
        close = getattr(chosen, "close", None)
        if close:
            close()
