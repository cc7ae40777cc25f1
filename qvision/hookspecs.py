"""Plugin hooks. A plugin module implements any of these with ``@qvision.hookimpl``.

Each hook receives a ``register`` callback and calls it once per class it contributes; the
built-in solvers, post-processors and problems use the same hooks, through the same
``qvision`` entry-point group, as a third-party package would.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("qvision")
hookimpl = pluggy.HookimplMarker("qvision")


@hookspec
def register_solvers(register):
    """Register solver classes (subclasses of :class:`qvision.Solver`) by calling ``register(cls)``."""


@hookspec
def register_postprocessors(register):
    """Register post-processor classes (subclasses of :class:`qvision.PostProcessor`)."""


@hookspec
def register_problems(register):
    """Register problem classes (subclasses of :class:`qvision.Problem`), keyed by their ``kind``."""
