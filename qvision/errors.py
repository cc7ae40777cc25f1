"""Errors raised by qvision.

Every error names what went wrong and what to do about it. Input errors subclass
``ValueError`` (or ``KeyError`` for unknown names) so that callers who do not know qvision
can still catch them with the built-in types.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "QvisionError",
    "ValidationError",
    "UnknownNameError",
    "UnknownSolverError",
    "UnknownParameterError",
    "UnsupportedProblemError",
    "MissingDependencyError",
    "BudgetError",
    "StateBudgetError",
    "LicenceError",
    "SolverUnavailableError",
    "PluginError",
    "ParameterError",
    "WorkerDiedError",
    "BenchInterrupted",
    "EmbeddingError",
    "WindowError",
    "MissingExtraError",
    "OutputError",
]


def _rebuild(cls, args, state):
    error = cls.__new__(cls)
    error.args = args
    error.__dict__.update(state)
    return error


class QvisionError(Exception):
    """Base class of every error qvision raises on purpose.

    Every subclass pickles with its message and fields intact, whatever its ``__init__``
    takes, so an error raised in a worker process reaches the parent as itself.
    """

    def __reduce__(self):
        return _rebuild, (type(self), self.args, dict(self.__dict__))


class ValidationError(QvisionError, ValueError):
    """A model input is malformed.

    Parameters
    ----------
    field : str
        The name of the offending input, as the user passed it.
    problem : str
        What is wrong with it.
    fix : str
        What the user can do.
    """

    def __init__(self, field: str, problem: str, fix: str):
        self.field = field
        self.problem = problem
        self.fix = fix
        super().__init__(f"{field}: {problem}; {fix}")


class UnknownNameError(QvisionError, KeyError):
    """A name (solver, parameter, problem kind, ...) that nothing is registered under."""

    def __init__(self, what: str, name: str, valid: Iterable[str], hint: str = "", *,
                 owner: str = ""):
        self.what = what
        self.name = name
        self.valid = sorted(valid)
        listing = ", ".join(self.valid) if self.valid else "(none registered)"
        message = f"unknown {what} {name!r}" + (f" of {owner}" if owner else "")
        close = difflib.get_close_matches(str(name), self.valid, n=1)
        if close:
            message += f" (did you mean {close[0]!r}?)"
        message += f"; valid {what}s: {listing}"
        if hint:
            message += f". {hint}"
        self.message = message
        super().__init__(message)

    def __str__(self) -> str:  # KeyError would otherwise print the repr of the message
        return self.message


class UnknownSolverError(UnknownNameError):
    """``solve(..., solver=NAME)`` named no registered solver."""

    def __init__(self, name: str, valid: Iterable[str], hint: str = ""):
        super().__init__(
            "solver", name, valid,
            ("Run `qvision solvers` to see each solver's availability, or install the plugin "
             "that provides it. " + hint).strip(),
        )


class UnknownParameterError(UnknownNameError):
    """A keyword argument that the chosen solver or post-processor does not take."""

    def __init__(self, owner: str, name: str, valid: Iterable[str]):
        super().__init__("parameter", name, valid, owner=owner)


class UnsupportedProblemError(QvisionError, ValueError):
    """A solver was given a problem type it cannot handle."""


class MissingDependencyError(QvisionError, ImportError):
    """An optional dependency is not installed."""

    def __init__(self, what: str, module: str, extra: str = ""):
        self.module = module
        self.extra = extra
        command = f"pip install 'qvision[{extra}]'" if extra else f"pip install {module}"
        super().__init__(
            f"{what} needs the Python module {module!r}, which is not installed; "
            f"install it with `{command}`"
        )


class BudgetError(QvisionError, ValueError):
    """The work asked for is hopeless at this size: refused before it starts."""


class StateBudgetError(BudgetError):
    """An exact enumeration would visit more states than allowed."""


class LicenceError(QvisionError, RuntimeError):
    """A solver's licence does not allow this model."""


class SolverUnavailableError(QvisionError, RuntimeError):
    """A solver backend (a QPU, a cloud service) cannot be reached or is not configured."""


class PluginError(QvisionError, TypeError):
    """A plugin breaks the contract: a misspelt hook, a bad declaration, a wrong return type."""


class MissingExtraError(QvisionError, AttributeError):
    """A solution accessor whose post-processor did not run on this solution."""


class OutputError(QvisionError, OSError):
    """An output cannot be written: a read-only or full disk, no permission. The message
    names the user's path and the fix."""

    def __init__(self, message: str):
        self.message = message
        super().__init__(message)

    def __str__(self) -> str:  # OSError would otherwise print its errno fields
        return self.message


class ParameterError(ValidationError):
    """A plugin parameter has a wrong type, is out of range, or is not one of the choices."""

    def __init__(self, owner: str, name: str, value, rule: str):
        self.owner, self.name, self.value, self.rule = owner, name, value, rule
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        super().__init__(f"{owner} parameter {name}", f"is {shown}", f"use {rule}")


class WorkerDiedError(QvisionError, RuntimeError):
    """A worker process ended while running a job (an infrastructure failure, not the job's)."""


class BenchInterrupted(QvisionError, KeyboardInterrupt):
    """Ctrl-C during a bench run; the rows recorded so far are kept."""


class EmbeddingError(QvisionError, RuntimeError):
    """minorminer found no embedding of the problem into the target graph."""


class WindowError(QvisionError, RuntimeError):
    """A tracking window's solve failed; the message names the window and the cause."""

