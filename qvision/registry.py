"""The plugin manager and the registries of solvers, post-processors and problems."""

from __future__ import annotations

import importlib.metadata
from functools import cache

import pluggy

from . import hookspecs
from .errors import QvisionError, UnknownNameError, UnknownSolverError

__all__ = ["plugin_manager", "register_plugin", "solvers", "postprocessors", "problem_kinds",
           "get_solver", "get_postprocessor", "get_problem_class"]

ENTRY_POINT_GROUP = "qvision"


@cache
def plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager, with every ``qvision`` entry point loaded."""
    manager = pluggy.PluginManager("qvision")
    manager.add_hookspecs(hookspecs)
    manager.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
    return manager


def register_plugin(plugin, name: str | None = None) -> None:
    """Register a plugin object or module at run time (as an entry point would)."""
    plugin_manager().register(plugin, name=name)
    _registry.cache_clear()


def unregister_plugin(plugin) -> None:
    """Remove a plugin registered with :func:`register_plugin`."""
    plugin_manager().unregister(plugin)
    _registry.cache_clear()


@cache
def _registry(hook_name: str) -> dict[str, type]:
    found: dict[str, type] = {}

    def register(cls) -> None:
        key = cls.kind if hook_name == "register_problems" else cls.name
        if key in found and found[key] is not cls:
            raise QvisionError(f"two plugins register {key!r}: {found[key].__module__} and "
                               f"{cls.__module__}; uninstall one of them")
        found[key] = cls

    getattr(plugin_manager().hook, hook_name)(register=register)
    return found


def _entry_points_hint() -> str:
    if importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        return ""
    return (" No qvision entry points are installed: install qvision with "
            "`pip install -e .` from its source folder so that its built-in plugins register.")


def solvers() -> list[str]:
    """Names of every registered solver, sorted."""
    return sorted(_registry("register_solvers"))


def postprocessors() -> list[str]:
    """Names of every registered post-processor, sorted."""
    return sorted(_registry("register_postprocessors"))


def problem_kinds() -> list[str]:
    """Kinds of every registered problem family, sorted."""
    return sorted(_registry("register_problems"))


def get_solver(name: str):
    """The solver class registered as ``name``."""
    table = _registry("register_solvers")
    if name not in table:
        error = UnknownSolverError(name, table)
        error.message += _entry_points_hint()
        raise error
    return table[name]


def get_postprocessor(name: str):
    """The post-processor class registered as ``name``."""
    table = _registry("register_postprocessors")
    if name not in table:
        raise UnknownNameError("post-processor", name, table, _entry_points_hint().strip())
    return table[name]


def get_problem_class(kind: str):
    """The problem class registered under ``kind``."""
    table = _registry("register_problems")
    if kind not in table:
        raise UnknownNameError("problem kind", kind, table, _entry_points_hint().strip())
    return table[kind]
