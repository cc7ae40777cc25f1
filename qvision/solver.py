"""The solver and post-processor contracts.

A solver is a class with a ``run`` method whose keyword-only arguments are its parameters.
It declares what it consumes:

* ``"bqm"`` — it samples the penalised :meth:`BinaryProgram.to_bqm` (neal, dwave);
* ``"program"`` — it reads the constrained program itself (exhaustive, gurobi, scip);
* ``"problem"`` — it needs the domain problem (classical baselines).

Availability is checked with :func:`importlib.util.find_spec`, which finds a module without
importing it, so listing solvers never loads a heavy native library.
"""

from __future__ import annotations

import abc
import importlib.util
import inspect
from typing import Any, ClassVar

from .errors import MissingDependencyError, UnknownParameterError, UnsupportedProblemError
from .program import BinaryProgram
from .result import Result

__all__ = ["Solver", "PostProcessor", "CONSUMES"]

CONSUMES = ("bqm", "program", "problem")


def _keyword_parameters(method) -> dict[str, inspect.Parameter]:
    return {name: p for name, p in inspect.signature(method).parameters.items()
            if p.kind is inspect.Parameter.KEYWORD_ONLY}


class _Plugin:
    name: ClassVar[str]
    summary: ClassVar[str] = ""
    required_modules: ClassVar[tuple[str, ...]] = ()
    extra: ClassVar[str] = ""

    @classmethod
    def missing_module(cls) -> str | None:
        """The first required module that cannot be found, or ``None``."""
        for module in cls.required_modules:
            try:
                if importlib.util.find_spec(module) is None:
                    return module
            except (ImportError, ValueError):  # a parent package is missing
                return module
        return None

    @classmethod
    def availability(cls) -> tuple[bool, str]:
        """``(True, "")`` when every required module can be imported, else why not."""
        module = cls.missing_module()
        if module is None:
            return True, ""
        hint = f"pip install 'qvision[{cls.extra}]'" if cls.extra else f"pip install {module}"
        return False, f"needs {module} ({hint})"

    @classmethod
    def is_available(cls) -> bool:
        return cls.availability()[0]

    @classmethod
    def parameters(cls) -> dict[str, inspect.Parameter]:
        """The keyword-only parameters of ``run``, with their defaults."""
        return _keyword_parameters(cls.run)

    @classmethod
    def check_parameters(cls, params: dict[str, Any]) -> None:
        """Raise :class:`UnknownParameterError` for a name ``run`` does not take."""
        valid = cls.parameters()
        for key in params:
            if key not in valid:
                raise UnknownParameterError(f"{cls.kind_name} {cls.name!r}", key, valid)

    @classmethod
    def require(cls) -> None:
        """Raise :class:`MissingDependencyError` when the plugin cannot run here."""
        module = cls.missing_module()
        if module is not None:
            raise MissingDependencyError(f"{cls.kind_name} {cls.name!r}", module, cls.extra)

    kind_name: ClassVar[str] = "plugin"


class Solver(_Plugin, abc.ABC):
    """Base class of solver plugins.

    Subclasses set ``name``, ``consumes`` and optionally ``summary``,
    ``required_modules``, ``extra`` (the pip extra that installs them) and
    ``problem_types`` (for ``consumes = "problem"``), and implement :meth:`run`.
    """

    consumes: ClassVar[str]
    problem_types: ClassVar[tuple[type, ...]] = ()
    kind_name = "solver"

    @abc.abstractmethod
    def run(self, program: BinaryProgram, problem=None, **params) -> Result:
        """Solve ``program`` (compiled from ``problem``, which may be ``None``)."""

    @classmethod
    def check_problem(cls, problem) -> None:
        """Raise :class:`UnsupportedProblemError` when this solver cannot take ``problem``."""
        if cls.consumes == "problem" and not isinstance(problem, cls.problem_types or ()):
            kinds = ", ".join(t.__name__ for t in cls.problem_types)
            got = type(problem).__name__ if problem is not None else "a bare BinaryProgram"
            raise UnsupportedProblemError(
                f"solver {cls.name!r} solves {kinds} problems only, not {got}; "
                "pick a solver that consumes 'bqm' or 'program' (see `qvision solvers`)")


class PostProcessor(_Plugin, abc.ABC):
    """Base class of post-processor plugins: a solution in, a better-informed solution out."""

    kind_name = "post-processor"

    @abc.abstractmethod
    def run(self, solution, solver: str, solver_params: dict[str, Any], **params):
        """Return a new :class:`~qvision.Solution` derived from ``solution``.

        ``solver`` and ``solver_params`` allow post-processors that re-solve (Lagrangian
        tuning) to call the same solver again.
        """
