"""The plugin manager and the registries of solvers, post-processors and problems.

Every class a plugin registers is checked against its contract (:mod:`.contracts`). A plugin
that breaks the contract is rejected with a warning naming it, the others go on, and asking
for what it would have provided raises a :class:`~qvision.errors.PluginError` that says why.

A :class:`Registry` owns its pluggy manager and the tables built from it. The functions of
this module (``qvision.solvers()``, ``qvision.get_solver(name)``, ...) ask the current one,
which :func:`use_registry` swaps for a fresh one (a test that registers plugins).
"""

from __future__ import annotations

import importlib.metadata
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pluggy

from qvision.errors import PluginError, UnknownNameError, UnknownSolverError
from qvision.plugins_api import hookspecs
from qvision.plugins_api.contracts import CHECKS, register_checked
from qvision.plugins_api.solution import connect_registry

__all__ = ["Registry", "current_registry", "use_registry", "plugin_manager", "plugin_errors",
           "register_plugin", "unregister_plugin", "solvers", "postprocessors", "problem_kinds",
           "get_solver", "get_postprocessor", "get_problem_class", "accessors",
           "hook_implementations"]

ENTRY_POINT_GROUP = "qvision"

class Registry:
    """A pluggy manager with the ``qvision`` entry points, and the checked tables of what
    its plugins register (solvers, post-processors, problem kinds, solution accessors).

    Nothing is loaded until something is asked for: a lookup by name before anything else
    loads only the entry point of that name (built-in solver and post-processor plugins are
    named as what they register), every entry point is loaded on the first use of
    :attr:`manager` (a listing, a hook, a name no entry point carries), and each table on
    its first lookup.
    """

    def __init__(self, group: str = ENTRY_POINT_GROUP):
        self.group = group
        self._manager: pluggy.PluginManager | None = None
        self.load_errors: dict[str, str] = {}        # entry point -> why it was skipped
        self.rejections: dict[str, dict[str, str]] = {}  # hook -> class -> why
        self._tables: dict[str, dict[str, type]] = {}
        self._accessors: dict[str, tuple[str, Callable]] | None = None
        self._alone: dict[tuple[str, str], type | None] = {}  # lookups served by one entry point

    # ------------------------------------------------------------ plugins
    @property
    def manager(self) -> pluggy.PluginManager:
        """The plugin manager, with every entry point of the group loaded.

        An entry point that fails to import, or implements a hook qvision does not define, is
        skipped with a warning (see :meth:`errors`), so one broken plugin does not take the
        others down.
        """
        if self._manager is None:
            manager = pluggy.PluginManager("qvision")
            manager.add_hookspecs(hookspecs)
            for entry_point in importlib.metadata.entry_points(group=self.group):
                if manager.get_plugin(entry_point.name) is not None:
                    continue
                try:
                    plugin = entry_point.load()
                except Exception as error:  # noqa: BLE001 - any failure of foreign code
                    self._reject_plugin(entry_point.name, f"{entry_point.value}: {type(error).__name__}: {error}")
                    continue
                reason = register_checked(manager, plugin, entry_point.name)
                if reason is not None:
                    self._reject_plugin(entry_point.name, reason)
            self._manager = manager
        return self._manager

    def _reject_plugin(self, name: str, reason: str) -> None:
        self.load_errors[name] = reason
        warnings.warn(f"qvision plugin {name!r} is skipped: {reason}", stacklevel=4)

    def errors(self, hook: str | None = None) -> dict[str, str]:
        """Plugins (and classes) that were skipped, with the reason; with ``hook`` (such as
        ``"register_solvers"``) only the classes of that table, which is all that is built."""
        self.manager  # noqa: B018 - loads the entry points, recording their failures
        if hook is None:
            tables = self.all_rejections()
        else:
            self.table(hook)  # builds the table, and with it the rejections of that hook
            tables = {hook: self.rejections[hook]}
        return dict(self.load_errors) | {key: why for table in tables.values() for key, why in table.items()}

    def register(self, plugin, name: str | None = None) -> None:
        """Register a plugin object or module at run time (as an entry point would).

        Raises
        ------
        PluginError
            When the plugin implements a hook qvision does not define, or registers a class
            that breaks its contract; the plugin is then not registered.
        """
        manager = self.manager
        if name is None:
            name = getattr(plugin, "__name__", None) or f"{type(plugin).__qualname__}@{id(plugin):x}"
        reason = register_checked(manager, plugin, name)
        if reason is not None:
            raise PluginError(reason)
        self.clear()
        label = manager.get_name(plugin)
        for hook, table in self.all_rejections().items():
            for key, why in table.items():
                if why.startswith(f"plugin {label!r}"):
                    manager.unregister(plugin)
                    self.clear()
                    raise PluginError(why)

    def unregister(self, plugin) -> None:
        """Remove a plugin registered with :meth:`register`."""
        self.manager.unregister(plugin)
        self.clear()

    def clear(self) -> None:
        """Forget the tables (they are built again from the plugins on the next lookup)."""
        self._tables.clear()
        self._accessors = None
        self.rejections.clear()
        self._alone.clear()

    def implementations(self, hook_name: str) -> Iterator[tuple[str, Callable]]:
        """``(plugin name, function)`` for every implementation of a hook, in registration
        order (built-ins first, so a later plugin cannot take over a name they hold)."""
        for impl in getattr(self.manager.hook, hook_name).get_hookimpls():
            yield impl.plugin_name, impl.function

    # ------------------------------------------------------------ tables
    def table(self, hook_name: str) -> dict[str, type]:
        """Every class registered through ``hook_name`` that passes its contract, by name."""
        if hook_name in self._tables:
            return self._tables[hook_name]
        found: dict[str, type] = {}
        rejected: dict[str, str] = {}
        check = CHECKS[hook_name]
        for plugin, function in self.implementations(hook_name):
            def register(cls, plugin=plugin) -> None:
                try:
                    key = check(cls)
                except PluginError as error:
                    label = getattr(cls, "name", None) or getattr(cls, "kind", None) or repr(cls)
                    rejected[str(label)] = f"plugin {plugin!r}: {getattr(cls, '__name__', cls)}: {error}"
                    return
                if key in found and found[key] is not cls:
                    rejected[key] = (f"plugin {plugin!r}: {key!r} is registered twice ({found[key].__module__}"
                                     f" and {cls.__module__}); uninstall one of them")
                    return
                found[key] = cls

            try:
                function(register=register)
            except Exception as error:  # noqa: BLE001 - a broken plugin must not take others down
                rejected[f"{plugin}:{hook_name}"] = (f"plugin {plugin!r}: {hook_name} raised "
                                                     f"{type(error).__name__}: {error}")
        for key, why in rejected.items():
            if why not in self.rejections.get(hook_name, {}).values():
                warnings.warn(f"qvision: {why}; it is skipped", stacklevel=4)
        self.rejections[hook_name] = rejected
        self._tables[hook_name] = found
        return found

    def all_rejections(self) -> dict[str, dict[str, str]]:
        for hook in CHECKS:
            self.table(hook)
        return dict(self.rejections)

    def hint(self) -> str:
        if not importlib.metadata.entry_points(group=self.group):
            return ("No qvision entry points are installed: install qvision with "
                    "`pip install -e .` from its source folder so that its built-in plugins register.")
        broken = sorted(self.load_errors)
        return f"Skipped plugins (see qvision.plugins_api.registry.plugin_errors()): {', '.join(broken)}." if broken else ""

    def _from_its_entry_point(self, hook_name: str, name: str) -> type | None:
        """Before the entry points are loaded: the class ``name`` from the entry point of
        that name alone, checked by the same contract as the tables; ``None`` where there
        is no such entry point, it fails, or it does not register ``name`` (the full load
        then finds it, or says why not)."""
        key = (hook_name, name)
        if key not in self._alone:
            self._alone[key] = None
            points = [p for p in importlib.metadata.entry_points(group=self.group) if p.name == name]
            try:
                plugin = points[0].load() if len(points) == 1 else None
            except Exception:  # noqa: BLE001 - the full load records why
                plugin = None
            manager = pluggy.PluginManager("qvision")
            manager.add_hookspecs(hookspecs)
            if plugin is not None and register_checked(manager, plugin, name) is None:
                found: list[type] = []

                def register(cls) -> None:
                    try:
                        if CHECKS[hook_name](cls) == name:
                            found.append(cls)
                    except PluginError:
                        pass  # the full load reports the rejection

                try:
                    for implementation in getattr(manager.hook, hook_name).get_hookimpls():
                        implementation.function(register=register)
                except Exception:  # noqa: BLE001 - the full load records why
                    found.clear()
                self._alone[key] = found[0] if len(found) == 1 else None
        return self._alone[key]

    def lookup(self, hook_name: str, what: str, name: str, error=None) -> type:
        """The class registered as ``name``, or the error that says why there is none."""
        if self._manager is None:
            alone = self._from_its_entry_point(hook_name, name)
            if alone is not None:
                return alone
        table = self.table(hook_name)
        if name in table:
            return table[name]
        why = self.rejections.get(hook_name, {}).get(name)
        if why is not None:
            raise PluginError(f"{what} {name!r} was rejected: {why}")
        if error is not None:
            raise error(name, table, self.hint())
        raise UnknownNameError(what, name, table, self.hint())

    def accessors(self) -> dict[str, tuple[str, Callable[[Any, Any], Any]]]:
        """Solution attributes that post-processors provide: name -> (post-processor, accessor)."""
        if self._accessors is None:
            table: dict[str, tuple[str, Callable]] = {}
            for name, cls in sorted(self.table("register_postprocessors").items()):
                for attribute, accessor in cls.accessors().items():
                    if attribute in table:
                        warnings.warn(f"qvision: post-processors {table[attribute][0]!r} and {name!r} "
                                      f"both provide solution.{attribute}; {table[attribute][0]!r} keeps it",
                                      stacklevel=3)
                        continue
                    table[attribute] = (name, accessor)
            self._accessors = table
        return self._accessors


_current = Registry()


def current_registry() -> Registry:
    """The registry the functions of this module ask."""
    return _current


@contextmanager
def use_registry(registry: Registry | None = None) -> Iterator[Registry]:
    """Within the block, the module's functions ask ``registry`` (a fresh one by default);
    the one before is back afterwards. What a test registers then stays in the test."""
    global _current
    saved, _current = _current, Registry() if registry is None else registry
    try:
        yield _current
    finally:
        _current = saved


def plugin_manager() -> pluggy.PluginManager:
    """The current registry's plugin manager, with every ``qvision`` entry point loaded."""
    return _current.manager


def plugin_errors(hook: str | None = None) -> dict[str, str]:
    """Plugins (and classes) that were skipped, with the reason (:meth:`Registry.errors`)."""
    return _current.errors(hook)


def register_plugin(plugin, name: str | None = None) -> None:
    """Register a plugin object or module at run time, as an entry point would.

    Parameters
    ----------
    plugin : module or object
        Anything with ``@qvision.hookimpl`` functions (``register_solvers``, ...).
    name : str, optional
        Its name in the registry (default: the module's ``__name__``).

    Raises
    ------
    PluginError
        When it implements a hook qvision does not define or registers a class that breaks
        its contract (see :meth:`Registry.register`); nothing is registered then.

    Examples
    --------
    >>> import qvision
    >>> class Zero(qvision.Solver):
    ...     name, consumes, summary = "all-zero", "program", "every variable 0"
    ...     def run(self, program):
    ...         return qvision.Result.from_samples(program, [[0] * program.num_variables])
    >>> class Plugin:
    ...     @qvision.hookimpl
    ...     def register_solvers(self, register):
    ...         register(Zero)
    >>> plugin = Plugin()
    >>> qvision.register_plugin(plugin, "zero-plugin")
    >>> "all-zero" in qvision.solvers()
    True
    >>> qvision.unregister_plugin(plugin)
    >>> "all-zero" in qvision.solvers()
    False
    """
    _current.register(plugin, name)


def unregister_plugin(plugin) -> None:
    """Remove a plugin registered with :func:`register_plugin`.

    Parameters
    ----------
    plugin : module or object
        The object that was registered.

    Examples
    --------
    >>> import qvision
    >>> class Empty:
    ...     @qvision.hookimpl
    ...     def register_solvers(self, register):
    ...         pass
    >>> plugin = Empty()
    >>> before = qvision.solvers()
    >>> qvision.register_plugin(plugin, "empty-plugin"); qvision.unregister_plugin(plugin)
    >>> qvision.solvers() == before
    True
    """
    _current.unregister(plugin)


def hook_implementations(hook_name: str) -> Iterator[tuple[str, Callable]]:
    """``(plugin name, function)`` for every implementation of a hook, in registration order."""
    return _current.implementations(hook_name)


def solvers() -> list[str]:
    """Names of every registered solver, sorted (the built-in ones and every plugin's).

    Examples
    --------
    >>> import qvision
    >>> {"exhaustive", "neal", "scip"} <= set(qvision.solvers())
    True
    """
    return sorted(_current.table("register_solvers"))


def postprocessors() -> list[str]:
    """Names of every registered post-processor, sorted.

    Examples
    --------
    >>> import qvision
    >>> {"boltzmann", "maxset"} <= set(qvision.postprocessors())
    True
    """
    return sorted(_current.table("register_postprocessors"))


def problem_kinds() -> list[str]:
    """Kinds of every registered problem family, sorted (the ``kind`` of problem files).

    Examples
    --------
    >>> import qvision
    >>> "balanced-kmeans" in qvision.problem_kinds()
    True
    """
    return sorted(_current.table("register_problems"))


def get_solver(name: str) -> type:
    """The solver class registered as ``name``.

    Parameters
    ----------
    name : str
        One of :func:`solvers`.

    Raises
    ------
    UnknownSolverError
        For any other name, with the closest registered one.

    Examples
    --------
    >>> import qvision
    >>> qvision.get_solver("exhaustive").consumes
    'program'
    >>> qvision.get_solver("nael")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    qvision.errors.UnknownSolverError: unknown solver 'nael' (did you mean 'neal'?)...; valid solvers: ...
    """
    return _current.lookup("register_solvers", "solver", name, UnknownSolverError)


def get_postprocessor(name: str) -> type:
    """The post-processor class registered as ``name``.

    Parameters
    ----------
    name : str
        One of :func:`postprocessors`.

    Raises
    ------
    UnknownNameError
        For any other name, with the closest registered one.

    Examples
    --------
    >>> import qvision
    >>> qvision.get_postprocessor("boltzmann").name
    'boltzmann'
    """
    return _current.lookup("register_postprocessors", "post-processor", name)


def get_problem_class(kind: str) -> type:
    """The problem class registered under ``kind``."""
    return _current.lookup("register_problems", "problem kind", kind)


def accessors() -> dict[str, tuple[str, Callable[[Any, Any], Any]]]:
    """Solution attributes that post-processors provide: name -> (post-processor, accessor)."""
    return _current.accessors()


connect_registry(get_postprocessor, accessors)
