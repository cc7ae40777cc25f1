"""The dispatcher: give a solver what it consumes, read its answer back into a Result.

A ``bqm`` solver gets ``program.to_bqm(multipliers)`` through the
:class:`~qvision.composite.PenaltyComposite` (multiplier rounds, schedule, warm start) and
returns a :class:`dimod.SampleSet`;
a ``program`` solver gets the program; a ``problem`` solver gets the problem and the
program (both in :mod:`qvision.solver_call`). Whatever comes back is checked and made a
:class:`~qvision.Result`, so no solver converts for itself. :class:`Resolve` is the same call bound to one solver and its
parameters, which post-processors use to re-solve.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from .lazy import lazy_module
from .program import BinaryProgram, Multipliers
from .registry import get_solver
from .result import Result
from .solution import Solution
from .solver import Solver
from .solver_call import finish, prepare, run_direct

# dimod-based, loaded when a bqm solver runs: a MIQP or exact solve never pays for dimod.
_composite = lazy_module("qvision.composite")
_samplers = lazy_module("qvision.samplers")

__all__ = ["run_solver", "Resolve"]


def run_solver(program: BinaryProgram, problem, solver: str | type[Solver],
               params: Mapping[str, Any], resolved: Mapping[str, Any] | None = None) -> Result:
    """Run a solver (a name or a class) on an already compiled program; return its Result.

    ``params`` are checked against the solver's declarations first, so a wrong name, type
    or value fails here with one :class:`~qvision.QvisionError` line, before any work;
    ``resolved`` is that check's outcome where the caller has it already.
    """
    cls = get_solver(solver) if isinstance(solver, str) else solver
    if cls.consumes != "bqm":
        return run_direct(program, problem, cls, params, resolved)
    resolved = prepare(cls, problem, params, resolved)
    start = time.perf_counter()
    run_params = {k: v for k, v in resolved.items() if k in cls.run_parameters()}
    # penalties, schedule and warm start: the composite's job
    result = _composite.PenaltyComposite(_samplers.SolverSampler(cls)).sample_program(
        program, multipliers=resolved.get("multipliers"), **run_params)
    return finish(cls, result, params, start)


class Resolve:
    """A re-solve callable bound to one solver, its parameters, a program and its problem.

    ``resolve(multipliers=λ)`` solves again with new penalty multipliers;
    ``resolve(num_reads=5000)`` with a parameter changed. Everything else stays as the
    first solve had it.

    Parameters
    ----------
    solver : Solver class
    params : mapping
        The solver's parameters of the first solve.
    program : BinaryProgram
    problem : Problem, optional
        The problem the program came from (``None`` for a bare program).

    Examples
    --------
    >>> import qvision
    >>> program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> resolve = Resolve(qvision.get_solver("exhaustive"), {}, program)
    >>> float(resolve().objectives.min()), resolve.calls
    (-1.0, 1)
    """

    def __init__(self, solver: type[Solver], params: Mapping[str, Any], program: BinaryProgram,
                 problem=None):
        self.solver = solver
        self.params = dict(params)
        self.program = program
        self.problem = problem
        self.calls = 0
        self.preceding: list[tuple[type, dict[str, Any]]] = []  # post-processors run so far

    @property
    def supports_multipliers(self) -> bool:
        return self.solver.supports_multipliers

    @property
    def name(self) -> str:
        return self.solver.name

    @property
    def temperature_schedule(self) -> bool:
        return self.solver.temperature_schedule

    def __call__(self, *, multipliers: Multipliers = None, **overrides: Any) -> Result:
        params = {**self.params, **overrides}
        if multipliers is not None:
            params["multipliers"] = multipliers
        self.calls += 1
        return run_solver(self.program, self.problem, self.solver, params)

    @property
    def sample_count(self) -> int | None:
        """How many samples the solver returns now, when it declares the parameter."""
        name = self.solver.sample_count_parameter
        if name is None:
            return None
        return self.solver.resolve_parameters(self.params)[name]

    def more_samples(self, factor: int = 8):
        """The solution again with ``factor`` times the samples, the post-processors that
        ran before the caller applied again; ``None`` when the solver declares no
        ``sample_count_parameter``."""
        count = self.sample_count
        if count is None:
            return None
        self.params[self.solver.sample_count_parameter] = int(count * factor)
        solution = Solution(self.problem, self.program, self())
        preceding, self.preceding = self.preceding, []
        for post_cls, options in preceding:
            solution = post_cls().run(solution, self, **options)
            self.preceding.append((post_cls, options))
        return solution

    def __repr__(self) -> str:
        return f"Resolve({self.solver.name!r}, {self.params})"
