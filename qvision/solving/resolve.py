"""The re-solve callable that post-processors get: the same solver and parameters, bound to
one program, solving again with new multipliers or changed parameters."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.result import Result
from qvision.plugins_api.solution import Solution
from qvision.plugins_api.solver import Solver
from qvision.program.binary_program import BinaryProgram, Multipliers
from qvision.solving.multipliers import KEY as MULTIPLIERS_KEY
from qvision.solving.run import SolverCall, run_solver

__all__ = ["Resolve"]


class Resolve:
    """A re-solve callable bound to one solver, its parameters, a program and its problem.

    ``resolve(multipliers=λ)`` solves again with new penalty multipliers;
    ``resolve(num_reads=5000)`` with a parameter changed. Everything else stays as the
    first solve had it; only what changes is checked again.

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
        self._bind(SolverCall.checked(solver, params), program, problem)

    @classmethod
    def bound(cls, call: SolverCall, program: BinaryProgram, problem=None) -> "Resolve":
        """A Resolve of a call whose parameters were checked already (by :func:`qvision.solve`)."""
        resolve = cls.__new__(cls)
        resolve._bind(call, program, problem)
        return resolve

    def _bind(self, call: SolverCall, program: BinaryProgram, problem) -> None:
        self.call = call
        self.program = program
        self.problem = problem
        self.calls = 0
        self.preceding: list[tuple[type, dict[str, Any]]] = []  # post-processors run so far

    @property
    def solver(self) -> type[Solver]:
        return self.call.solver

    @property
    def params(self) -> dict[str, Any]:
        """The parameters as the caller gave them."""
        return self.call.given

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
        if multipliers is not None:
            overrides[MULTIPLIERS_KEY] = multipliers
        call = self.call.updated(overrides)
        if overrides and self.solver.consumes == "bqm":  # more reads may be hopeless where fewer were not
            self.solver.check_size(ProblemSize.of(self.program), call.resolved)
        self.calls += 1
        return run_solver(self.program, self.problem, call)

    @property
    def sample_count(self) -> int | None:
        """How many samples the solver returns now, when it declares the parameter."""
        name = self.solver.sample_count_parameter
        return None if name is None else self.call.resolved[name]

    def more_samples(self, factor: int = 8):
        """The solution again with ``factor`` times the samples, the post-processors that
        ran before the caller applied again; ``None`` when the solver declares no
        ``sample_count_parameter``."""
        count = self.sample_count
        if count is None:
            return None
        self.call = self.call.updated({self.solver.sample_count_parameter: int(count * factor)})
        solution = Solution(self.problem, self.program, self())
        preceding, self.preceding = self.preceding, []
        for post_cls, options in preceding:
            solution = post_cls().run(solution, self, **options)
            self.preceding.append((post_cls, options))
        return solution

    def __repr__(self) -> str:
        return f"Resolve({self.solver.name!r}, {self.params})"
