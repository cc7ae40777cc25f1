"""Plugin hooks. A plugin module implements any of these with ``@qvision.hookimpl``.

Each ``register_*`` hook receives a ``register`` callback and calls it once per thing it
contributes; the built-in solvers, post-processors and problem families use the same hooks,
through the same ``qvision`` entry-point group, as a third-party package would. A hook
name qvision does not define is an error that names the plugin.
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


@hookspec
def register_commands(cli):
    """Add CLI commands: ``cli.add_command(name, handler, help=...)`` returns an argparse parser."""


@hookspec
def register_known_answers(register):
    """Register conformance cases (:class:`qvision.testing.KnownAnswer`) for every solver."""
