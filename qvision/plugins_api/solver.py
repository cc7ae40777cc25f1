"""The solver and post-processor contracts.

A solver is a class with a ``run`` method and a ``parameters`` declaration
(:mod:`qvision.params`). It declares what it consumes, and the solve pipeline
(:func:`qvision.solve`) hands it exactly that:

* ``"bqm"`` — ``run(bqm, **params)`` gets the penalised :class:`dimod.BinaryQuadraticModel`
  built with the requested multipliers and returns a :class:`dimod.SampleSet`;
* ``"program"`` — ``run(program, **params)`` gets the constrained
  :class:`~qvision.BinaryProgram` and returns a :class:`~qvision.Result`;
* ``"problem"`` — ``run(problem, program, **params)`` gets the declared problem too
  (classical baselines) and returns a :class:`~qvision.Result`.

Capabilities are declared, never inferred from names: ``supports_multipliers`` (a program
solver that uses penalty multipliers; every ``bqm`` solver does, since the solve pipeline builds
its BQM), ``exact_partition_function`` (its Result carries a
:class:`~qvision.plugins_api.result.PartitionFunction`) and ``sample_count_parameter`` (the parameter
that sets how many samples come back).

Availability is checked with :func:`importlib.util.find_spec`, which finds a module without
importing it, so listing solvers never loads a heavy native library.
"""

from __future__ import annotations

import abc
import importlib.util
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from qvision.errors import MissingDependencyError, UnsupportedProblemError
from qvision.params import Multipliers, Param, resolve_parameters

if TYPE_CHECKING:
    import dimod

    from qvision.plugins_api.budget import ProblemSize
    from qvision.plugins_api.problem import Problem
    from qvision.plugins_api.result import Result
    from qvision.plugins_api.solution import Solution
    from qvision.program.binary_program import BinaryProgram
    from qvision.solving.resolve import Resolve

__all__ = ["Solver", "PostProcessor", "CONSUMES", "MULTIPLIERS"]

CONSUMES = ("bqm", "program", "problem")

# The core parameter of every solver that supports multipliers.
MULTIPLIERS = Multipliers(doc="penalty multipliers of the BQM: 'auto' (estimated, raised while "
                                "they do not hold), 'provable', or values")


class _Plugin:
    name: ClassVar[str]
    category: ClassVar[str] = "plugin"
    summary: ClassVar[str] = ""
    required_modules: ClassVar[tuple[str, ...]] = ()
    extra: ClassVar[str] = ""
    parameters: ClassVar[Mapping[str, Param]] = {}

    @classmethod
    def declared_parameters(cls) -> dict[str, Param]:
        """Every parameter a caller may pass, with its declaration."""
        return dict(cls.parameters)

    @classmethod
    def resolve_parameters(cls, params: Mapping[str, Any]) -> dict[str, Any]:
        """``params`` checked against the declarations, with the defaults filled in."""
        return resolve_parameters(cls, params)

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
    def require(cls) -> None:
        """Raise :class:`MissingDependencyError` when the plugin cannot run here."""
        module = cls.missing_module()
        if module is not None:
            raise MissingDependencyError(f"{cls.category} {cls.name!r}", module, cls.extra)


class Solver(_Plugin, abc.ABC):
    """Base class of solver plugins.

    Subclasses set ``name``, ``consumes``, ``parameters`` and optionally ``summary``,
    ``required_modules``, ``extra`` (the pip extra that installs them),
    ``problem_types`` (for ``consumes = "problem"``) and the capabilities, and implement
    :meth:`run` with the declared parameters as keyword-only arguments.

    Examples
    --------
    A solver that tries every one-hot assignment of the first equality row (a toy; see
    :func:`qvision.register_plugin` to put one in the registry):

    >>> import numpy as np, qvision
    >>> from qvision.params import Int
    >>> class OneHot(qvision.Solver):
    ...     name, consumes, summary = "one-hot", "program", "every single 1"
    ...     parameters = {"repeat": Int(1, low=1, doc="copies of each state")}
    ...     def run(self, program, *, repeat):
    ...         states = np.repeat(np.eye(program.num_variables, dtype=np.uint8), repeat, axis=0)
    ...         return qvision.Result.from_samples(program, states)
    >>> program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> OneHot.resolve_parameters({})
    {'repeat': 1}
    >>> OneHot().run(program, repeat=1).objectives.tolist()
    [1.0, -1.0]
    """

    category = "solver"
    consumes: ClassVar[str]
    problem_types: ClassVar[tuple[type | str, ...]] = ()
    supports_multipliers: ClassVar[bool] = False
    exact_partition_function: ClassVar[bool] = False
    # The declared parameter that sets how many samples come back (num_reads, num_samples),
    # so that a post-processor can ask for more without knowing the solver.
    sample_count_parameter: ClassVar[str | None] = None
    # False: ``run`` reads only the problem (a ``problem`` solver that decodes it directly),
    # so :func:`qvision.solve` compiles the program only if something else reads it.
    reads_program: ClassVar[bool] = True
    # Takes ``beta_range=[hot, cold]`` inverse temperatures (annealers), so a post-processor
    # can ask for samples that stop at a temperature of its choosing.
    temperature_schedule: ClassVar[bool] = False
    # ``run`` takes ``initial_state=`` (the program's warm start, a 0/1 vector over its
    # variables) and starts some of its reads there (annealers with dimod initial states).
    takes_initial_states: ClassVar[bool] = False
    # Where on the log-β scale (0 hot, 1 cold) reads from a warm start begin their anneal
    # (``start_beta_range``); None: on the whole schedule.
    warm_start_cooling: ClassVar[float | None] = None
    # Keywords ``run`` takes that the solve pipeline supplies rather than the user (a warm
    # start); they are not declared parameters, and the registry does not ask for them.
    supplied_arguments: ClassVar[frozenset[str]] = frozenset()
    # The declared parameter that bounds the run's wall time in seconds, if any, so that a
    # caller with a deadline (tracking windows) can set it without knowing the solver.
    time_limit_parameter: ClassVar[str | None] = None
    # Parameter sets for a kind of use, asked for by name with :meth:`profile`; a caller
    # that solves many small warm-started programs asks for "warm-started-parts".
    profiles: ClassVar[dict[str, dict[str, Any]]] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if getattr(cls, "consumes", None) == "bqm":
            cls.supports_multipliers = True  # the solve pipeline builds the BQM from them

    @abc.abstractmethod
    def run(self, model: dimod.BinaryQuadraticModel | BinaryProgram | Problem, *args: Any,
            **params: Any) -> Result | dimod.SampleSet:
        """Solve what the solver consumes (see the module docstring)."""

    @classmethod
    def declared_parameters(cls) -> dict[str, Param]:
        params = dict(cls.parameters)
        if cls.supports_multipliers:
            params["multipliers"] = MULTIPLIERS
        return params

    @classmethod
    def profile(cls, name: str) -> dict[str, Any]:
        """The solver's parameters for a kind of use (``{}`` when it declares none)."""
        return dict(cls.profiles.get(name, {}))

    @classmethod
    def run_parameters(cls) -> set[str]:
        """The names ``run`` receives: the declared ones (``bqm`` solvers get no
        ``multipliers``), and ``initial_state`` where the solver takes initial states."""
        names = set(cls.declared_parameters())
        if cls.consumes == "bqm":
            names.discard("multipliers")
        if cls.takes_initial_states:
            names.add("initial_state")  # not a user parameter: the program's warm start
        return names

    @classmethod
    def check_size(cls, size: ProblemSize, params: dict[str, Any]) -> None:
        """Raise :class:`~qvision.errors.BudgetError` when ``params`` on a problem of ``size``
        is hopeless; called before compiling (estimated size) and after (exact size)."""

    @classmethod
    def takes_problem(cls, problem) -> bool:
        """Whether ``problem`` is of one of ``problem_types``: a class, or a registered problem
        kind by name (which lets a solver's module declare it without importing the family)."""
        return any(isinstance(problem, t) if isinstance(t, type) else getattr(problem, "kind", None) == t
                   for t in cls.problem_types)

    @classmethod
    def check_problem(cls, problem) -> None:
        """Raise :class:`UnsupportedProblemError` when this solver cannot take ``problem``."""
        if cls.consumes == "problem" and not cls.takes_problem(problem):
            kinds = ", ".join(getattr(t, "__name__", str(t)) for t in cls.problem_types)
            got = type(problem).__name__ if problem is not None else "a bare BinaryProgram"
            raise UnsupportedProblemError(
                f"solver {cls.name!r} solves {kinds} problems only, not {got}; "
                "pick a solver that consumes 'bqm' or 'program' (see `qvision solvers`)")


class PostProcessor(_Plugin, abc.ABC):
    """Base class of post-processor plugins: a solution in, a better-informed solution out.

    ``run`` receives the solution and a :class:`~qvision.solving.resolve.Resolve`, a callable bound to
    the same solver and parameters that re-solves with new multipliers or parameters. What
    a post-processor adds goes into ``solution.extras[name]`` (:meth:`Solution.with_extra`);
    :meth:`accessors` exposes it as attributes of the solution, and :meth:`report` turns it
    into JSON data for the CLI and the bench rows.

    Examples
    --------
    >>> import qvision
    >>> class Distinct(qvision.PostProcessor):
    ...     name, summary = "distinct", "how many distinct samples came back"
    ...     def run(self, solution, resolve):
    ...         return solution.with_extra(self.name, len({s.tobytes() for s in solution.result.samples}))
    >>> class Plugin:
    ...     @qvision.hookimpl
    ...     def register_postprocessors(self, register):
    ...         register(Distinct)
    >>> plugin = Plugin()
    >>> qvision.register_plugin(plugin, "distinct-plugin")
    >>> program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> qvision.solve(program, solver="exhaustive", post="distinct").distinct  # all 4 states
    4
    >>> qvision.unregister_plugin(plugin)
    """

    category = "post-processor"

    @abc.abstractmethod
    def run(self, solution: Solution, resolve: Resolve, **params) -> Solution:
        """Return a new :class:`~qvision.Solution` derived from ``solution``."""

    @classmethod
    def first_solve(cls, program: BinaryProgram, params: dict[str, Any]) -> dict[str, Any]:
        """Solver parameters that make the solve before this post-processor its own first
        step, so that solve is used rather than discarded (a multiplier tuner returns its
        starting multipliers). :func:`qvision.solve` applies them to the first solve when
        this is the first post-processor and the caller left those parameters at their
        defaults. The default asks for nothing."""
        return {}

    @classmethod
    def accessors(cls) -> dict[str, Callable[[Solution, Any], Any]]:
        """Solution attributes this post-processor provides: name -> ``f(solution, extra)``.

        The default exposes the extra itself under the post-processor's name.
        """
        return {cls.name: lambda solution, extra: extra}

    @classmethod
    def report(cls, extra: Any, solution: Solution) -> dict[str, Any]:
        """The extra as JSON data; its scalar entries become bench row fields."""
        to_dict = getattr(extra, "to_dict", None)
        if callable(to_dict):
            return to_dict()
        return dict(extra) if isinstance(extra, Mapping) else {"value": extra}
