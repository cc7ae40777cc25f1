"""Ctrl-C inside native loops that do not check for it themselves."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["deferred_interrupt"]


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
