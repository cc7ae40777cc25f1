"""The contract checks of the registry: whether a class a plugin registers is what its hook
promises (a class of the right base, a name, a valid ``consumes``, parameter declarations
that match ``run``), and whether a plugin implements only hooks that qvision defines. Each
check raises :class:`~qvision.errors.PluginError` saying what is wrong."""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Mapping

import pluggy

from qvision.errors import PluginError
from qvision.params import Param, _Reject
from qvision.plugins_api import hookspecs
from qvision.plugins_api.problem import Problem
from qvision.plugins_api.solution import Solution
from qvision.plugins_api.solver import CONSUMES, PostProcessor, Solver

__all__ = ["CHECKS", "register_checked"]

_HOOKS = sorted(name for name in vars(hookspecs) if name.startswith("register_"))


def _pending_error(manager: pluggy.PluginManager, plugin, name: str) -> str | None:
    """Why ``plugin`` implements a hook qvision does not define, or ``None``."""
    try:
        manager.check_pending()
    except pluggy.PluginValidationError:
        pass
    else:
        return None
    unknown = sorted(hook for hook in dir(manager.hook) if not hook.startswith("_")
                     and not getattr(manager.hook, hook).has_spec()
                     and any(impl.plugin is plugin for impl in getattr(manager.hook, hook).get_hookimpls()))
    hook = unknown[0] if unknown else "?"
    close = difflib.get_close_matches(hook, _HOOKS, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return (f"plugin {name!r} implements the hook {hook!r}, which qvision does not define"
            f"{hint}; valid hooks: {', '.join(_HOOKS)}")


def register_checked(manager: pluggy.PluginManager, plugin, name: str | None) -> str | None:
    """Register ``plugin``; on a misspelt hook unregister it again and return the reason."""
    try:
        manager.register(plugin, name=name)
    except (pluggy.PluginValidationError, ValueError) as error:
        return f"plugin {name!r} cannot be registered: {error}"
    reason = _pending_error(manager, plugin, name or str(plugin))
    if reason is not None:
        manager.unregister(plugin)
    return reason


# ---------------------------------------------------------------- contract checks
def _keyword_names(method) -> tuple[set[str], bool]:
    params = inspect.signature(method).parameters.values()
    names = {p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY}
    return names, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def _check_parameters(cls, expected_in_run: set[str], ignored: frozenset[str] = frozenset()) -> None:
    if not isinstance(cls.parameters, Mapping):
        raise PluginError("its parameters must be a mapping of names to qvision.params declarations")
    for key, param in cls.declared_parameters().items():
        if not isinstance(param, Param):
            raise PluginError(f"parameter {key!r} is declared as {type(param).__name__}, "
                              "not a qvision.params declaration (Int, Float, Choice, ...)")
        try:
            param.check(param.default)
        except _Reject:
            raise PluginError(f"the default {param.default!r} of parameter {key!r} breaks its "
                              f"own rule ({param.rule()})") from None
    names, catch_all = _keyword_names(cls.run)
    names -= ignored
    if not catch_all and names != expected_in_run:
        missing, extra = sorted(expected_in_run - names), sorted(names - expected_in_run)
        raise PluginError(f"run's keyword-only arguments do not match the declared parameters "
                          f"(declared but not taken: {missing}; taken but not declared: {extra})")


def _check_solver(cls) -> str:
    _check_class(cls, Solver, "qvision.Solver")
    consumes = getattr(cls, "consumes", None)
    if consumes not in CONSUMES:
        close = difflib.get_close_matches(str(consumes), CONSUMES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise PluginError(f"consumes is {consumes!r}{hint}; use one of {', '.join(CONSUMES)}")
    if consumes == "problem" and not cls.problem_types:
        raise PluginError("consumes 'problem' but declares no problem_types")
    if getattr(cls, "parameters_on_demand", False):
        return cls.name  # read from the wrapped sampler when first asked for, not here
    # Keywords the solve pipeline supplies (a warm start) are taken by run without a declaration.
    _check_parameters(cls, cls.run_parameters(),
                      ignored=frozenset(cls.supplied_arguments) - cls.run_parameters())
    return cls.name


def _check_postprocessor(cls) -> str:
    _check_class(cls, PostProcessor, "qvision.PostProcessor")
    _check_parameters(cls, set(cls.declared_parameters()))
    table = cls.accessors()
    if not isinstance(table, Mapping) or not all(callable(f) for f in table.values()):
        raise PluginError("accessors() must return a mapping of attribute names to callables")
    taken = sorted(name for name in table if hasattr(Solution, name) or name.startswith("_"))
    if taken:
        raise PluginError(f"its accessors {taken} would hide attributes of qvision.Solution; "
                          "rename them")
    return cls.name


def _check_problem(cls) -> str:
    _check_class(cls, Problem, "qvision.Problem", key="kind")
    return cls.kind


def _check_class(cls, base: type, base_name: str, key: str = "name") -> None:
    """A concrete subclass of ``base`` with a non-empty string ``key`` (its registry key)."""
    if not isinstance(cls, type) or not issubclass(cls, base):
        raise PluginError(f"registered {cls!r}, which is not a subclass of {base_name}")
    label = getattr(cls, key, None)
    if not isinstance(label, str) or not label:
        raise PluginError(f"{cls.__name__} has no {key} (a non-empty string)")
    if inspect.isabstract(cls):
        raise PluginError(f"{cls.__name__} leaves abstract methods unimplemented: "
                          f"{', '.join(sorted(cls.__abstractmethods__))}")


CHECKS = {"register_solvers": _check_solver, "register_postprocessors": _check_postprocessor,
           "register_problems": _check_problem}
