"""Where independent jobs run: in this process, a local process pool, or a Dask cluster.

The benchmark runner and windowed tracking hand their independent jobs to one of these.
Each offers ``map_unordered(fn, items)``, yielding ``(item, result)`` pairs as jobs finish;
a job that raises yields its exception as the result, so one failure does not stop the rest.

Local workers are forked where the platform allows it (so a user's script needs no
``if __name__ == "__main__"`` guard), close the files the parent marked with
:func:`close_in_workers` (the bench's lock stays the parent's alone), ignore Ctrl-C (the
parent answers it) and die with the parent, even when the parent is killed with SIGKILL
(Linux parent-death signal). A worker that dies mid-job
(killed by the OS for memory, or by a signal) costs only the jobs it and its siblings
were running: each yields a :class:`WorkerDiedError`, and the rest go on in a fresh pool.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from qvision.errors import (
    MissingDependencyError,
    SolverUnavailableError,
    ValidationError,
    WorkerDiedError,
)

__all__ = ["executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "WorkerDiedError",
           "close_in_workers"]

_PR_SET_PDEATHSIG = 1
_CLOSE_IN_WORKERS: set[int] = set()


@contextmanager
def close_in_workers(fd: int):
    """While the block runs, every worker started closes its copy of ``fd`` (a lock that
    only the parent may hold)."""
    _CLOSE_IN_WORKERS.add(fd)
    try:
        yield
    finally:
        _CLOSE_IN_WORKERS.discard(fd)


def _worker_start(parent: int) -> None:
    """In each worker: drop the parent's locks, ignore Ctrl-C, and die when the parent does."""
    for fd in _CLOSE_IN_WORKERS:
        try:
            os.close(fd)
        except OSError:
            pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # no prctl: workers then end when their queue closes
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


class SerialExecutor:
    """Runs every job in this process, in order (``workers=0``; useful for debugging)."""

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        for item in items:
            try:
                yield item, fn(item)
            except Exception as error:  # noqa: BLE001 - reported to the caller as a result
                yield item, error


class ProcessExecutor:
    """A local process pool that keeps at most ``workers`` jobs in flight."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        return ProcessPoolExecutor(max_workers=self.workers,
                                   mp_context=multiprocessing.get_context(method),
                                   initializer=_worker_start, initargs=(os.getpid(),))

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        pending = iter(items)
        running: dict = {}
        unsent = []  # refused by a pool that broke before they started: they run in the next
        exhausted = False
        while True:
            broken = False
            while not exhausted and len(running) < self.workers:
                item = unsent.pop() if unsent else next(pending, _END)
                if item is _END:
                    exhausted = True
                    break
                try:
                    running[self.pool.submit(fn, item)] = item
                except BrokenProcessPool:  # a worker died since the last wait
                    unsent.append(item)
                    broken = True
                    break
            if not running and not broken:
                return
            if broken:  # what finished before the pool broke still counts
                done = {future for future in running if future.done()}
            else:
                done = wait(running, return_when=FIRST_COMPLETED)[0]
            lost = []
            for future in done:
                item = running.pop(future)
                error = future.exception()
                if isinstance(error, BrokenProcessPool):
                    lost.append(item)
                else:
                    yield item, error if error is not None else future.result()
            if lost or broken:
                # Every job in flight is lost with the pool: report each, go on in a fresh one.
                lost += list(running.values())
                running.clear()
                self._replace_pool()
                for item in lost:
                    yield item, WorkerDiedError(_died_message())

    def _replace_pool(self) -> None:
        self.terminate()
        self.pool = self._new_pool()

    def terminate(self) -> None:
        """Stop every worker now (Ctrl-C, a broken pool)."""
        for process in list((getattr(self.pool, "_processes", None) or {}).values()):
            if process.is_alive():
                process.kill()
        self.pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


_END = object()


def _died_message() -> str:
    return ("a worker process died while running this job (killed by the operating system, "
            "for example for lack of memory, or by a signal); run it again, or with workers=0 "
            "to run it in this process")


class DaskExecutor:
    """A :class:`dask.distributed.Client` on a scheduler address or a new ``LocalCluster``."""

    CONNECT_TIMEOUT = 5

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
            try:
                self.client = Client(scheduler, timeout=self.CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as error:
                raise SolverUnavailableError(
                    f"the Dask scheduler {scheduler!r} could not be reached within "
                    f"{self.CONNECT_TIMEOUT} s ({type(error).__name__}); check the address "
                    "(tcp://host:8786), or use --scheduler local or --workers N") from None

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple[Any, Any]]:
        from dask.distributed import as_completed as dask_completed

        futures = {}
        for item in items:
            futures[self.client.submit(fn, item, pure=False)] = item
        for future in dask_completed(list(futures)):
            error = future.exception()
            yield futures[future], error if error is not None else future.result()

    def terminate(self) -> None:
        self.close()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def capped_workers(workers: int | None, jobs: int | None = None) -> int:
    """Local worker processes for ``jobs`` pieces of work: at most the jobs and the cores
    (more only start idle processes, each with its own imports). An explicit request that is
    cut says so in one line; the default (``None``) is all cores, cut silently."""
    cores = os.cpu_count() or 1
    wanted = cores if workers is None else workers
    limit = min(cores, jobs if jobs is not None else cores)
    if wanted <= max(limit, 1):
        return wanted
    chosen = max(limit, 1)
    if workers is not None:
        import warnings

        work = f"{jobs} pieces of work, " if jobs is not None and jobs < cores else ""
        warnings.warn(f"{workers} workers asked for; {chosen} started ({work}{cores} cores here)",
                      stacklevel=3)
    return chosen


@contextmanager
def executor(workers: int | None = None, scheduler: str | None = None, *, jobs: int | None = None):
    """The executor for ``workers`` local processes, or for a Dask ``scheduler``.

    ``scheduler="local"`` starts a Dask ``LocalCluster`` of ``workers`` processes; any other
    string is a scheduler address (``tcp://host:8786``). ``workers=0`` runs in-process. On
    Ctrl-C (or any error) the workers are stopped at once, not waited for. Local workers
    are capped at ``jobs`` (the work there is) and at the cores (:func:`capped_workers`).
    """
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 0):
        raise ValidationError("workers", f"is {workers!r}", "use 0 (in-process) or more workers")
    if scheduler:  # a cluster's workers are its own; the cap is for processes started here
        chosen = DaskExecutor(scheduler, max((os.cpu_count() or 1) if workers is None else workers, 1))
    else:
        workers = capped_workers(workers, jobs)
        chosen = SerialExecutor() if workers == 0 else ProcessExecutor(workers)
    try:
        yield chosen
    except BaseException:
        getattr(chosen, "terminate", lambda: None)()
        raise
    else:
        getattr(chosen, "close", lambda: None)()
