"""Ctrl-C and progress inside native sampling loops that report neither themselves."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from qvision.progress import progress_bar

__all__ = ["deferred_interrupt", "read_progress"]


@contextmanager
def deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Within the block, Ctrl-C sets a flag instead of raising; the yielded callable says
    whether it was pressed (hand it to a sampler's ``interrupt_function``), and leaving the
    block raises :class:`KeyboardInterrupt` if it was.

    Native samplers ignore an exception raised in their callback, so without this a Ctrl-C
    waits for every read to finish. Outside the main thread, or where Ctrl-C is ignored
    (worker processes), nothing changes.
    """
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, None):
        yield lambda: False
        return
    pressed: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: pressed.append(signum))
    try:
        yield lambda: bool(pressed)
    finally:
        signal.signal(signal.SIGINT, previous)
    if pressed:
        raise KeyboardInterrupt


@contextmanager
def read_progress(total: int, name: str) -> Iterator[Callable[[], None]]:
    """A progress bar of a sampler's reads, on a terminal and in the main process only
    (bench and track workers report through their own bars); yields the per-read tick."""
    import multiprocessing
    quiet = multiprocessing.parent_process() is not None
    with progress_bar(total=total, desc=f"{name} reads", unit="read", leave=False,
              disable=True if quiet else None, mininterval=0.5) as bar:
        yield lambda count=1: bar.update(count) and None
