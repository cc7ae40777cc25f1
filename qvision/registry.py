"""The plugin manager and the registries of solvers, post-processors and problems."""

from __future__ import annotations

import importlib.metadata
import warnings
from functools import cache

import pluggy

from . import hookspecs
from .errors import QvisionError, UnknownNameError, UnknownSolverError

__all__ = ["plugin_manager", "plugin_errors", "register_plugin", "unregister_plugin", "solvers", "postprocessors", "problem_kinds",
           "get_solver", "get_postprocessor", "get_problem_class"]

ENTRY_POINT_GROUP = "qvision"


_load_errors: dict[str, str] = {}


@cache
def plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager, with every ``qvision`` entry point loaded.

    An entry point that fails to import is skipped with a warning (see
    :func:`plugin_errors`), so one broken plugin does not take the others down.
    """
    manager = pluggy.PluginManager("qvision")
    manager.add_hookspecs(hookspecs)
    for entry_point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if manager.get_plugin(entry_point.name) is not None:
            continue
        try:
            plugin = entry_point.load()
        except Exception as error:  # noqa: BLE001 - any failure of foreign code
            _load_errors[entry_point.name] = f"{entry_point.value}: {type(error).__name__}: {error}"
            warnings.warn(f"qvision plugin {entry_point.name!r} failed to load "
                          f"({_load_errors[entry_point.name]}); it is skipped", stacklevel=2)
            continue
        manager.register(plugin, name=entry_point.name)
    return manager


def plugin_errors() -> dict[str, str]:
    """Entry points that failed to load, with the reason."""
    plugin_manager()
    return dict(_load_errors)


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
