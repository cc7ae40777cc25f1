"""Run one solver on what it consumes and read its answer back into a :class:`~qvision.Result`.

A :class:`SolverCall` is a solver with its parameters, checked once where the call is made;
everything below takes it as it is. :func:`run_solver` hands a ``bqm`` solver the penalised
BQM round by round (:func:`~qvision.solving.multipliers.sample_penalised`), a ``program``
solver the program and a ``problem`` solver the problem and the program, then checks what
came back and stamps its ``info``, so no solver converts for itself.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from qvision.errors import PluginError
from qvision.jsonable import jsonable
from qvision.lazy import lazy_module
from qvision.params import check_given
from qvision.plugins_api.annealing import schedule_parameters
from qvision.plugins_api.registry import get_solver
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver
from qvision.program.binary_program import BinaryProgram
from qvision.solving.multipliers import (
    program_solver_parameters,
    requested_multipliers,
    sample_penalised,
)

dimod = lazy_module("dimod")  # a MIQP or exact solve never pays for it

__all__ = ["SolverCall", "run_solver", "bqm_answer"]


@dataclass(frozen=True)
class SolverCall:
    """A solver and its parameters, checked once.

    Attributes
    ----------
    solver : Solver class
    given : dict
        The parameters as the caller gave them (what a result's ``info`` records).
    resolved : dict
        Every declared parameter, checked, with the defaults filled in.

    Examples
    --------
    >>> call = SolverCall.checked("neal", {"num_reads": 20})
    >>> call.resolved["num_reads"], call.resolved["num_sweeps"], call.given
    (20, 1000, {'num_reads': 20})
    >>> call.updated({"seed": 3}).given
    {'num_reads': 20, 'seed': 3}
    """

    solver: type[Solver]
    given: dict[str, Any] = field(default_factory=dict)
    resolved: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def checked(cls, solver: str | type[Solver], params: Mapping[str, Any]) -> "SolverCall":
        """``params`` of ``solver`` (a name or a class) checked against its declarations, and
        the solver's extra checked installed: a wrong name, type or value, or a missing
        extra, is one :class:`~qvision.QvisionError` line, before any work."""
        solver_cls = get_solver(solver) if isinstance(solver, str) else solver
        resolved = solver_cls.resolve_parameters(params)
        solver_cls.require()  # before a size check that may need the extra's own modules
        return cls(solver_cls, dict(params), resolved)

    def updated(self, changes: Mapping[str, Any]) -> "SolverCall":
        """The same call with ``changes`` to its parameters; only those are checked."""
        if not changes:
            return self
        checked = check_given(self.solver, changes)
        return replace(self, given={**self.given, **changes}, resolved={**self.resolved, **checked})

    def run_parameters(self) -> dict[str, Any]:
        """The resolved parameters that the solver's ``run`` takes."""
        names = self.solver.run_parameters()
        return {k: v for k, v in self.resolved.items() if k in names}


def run_solver(program: BinaryProgram, problem, call: SolverCall) -> Result:
    """Run ``call`` on a compiled ``program`` (and the ``problem`` it came from, or ``None``)."""
    cls = call.solver
    cls.check_problem(problem)  # its extra was checked with its parameters (SolverCall.checked)
    start = time.perf_counter()
    if cls.consumes == "bqm":
        result = _sample_bqm(cls, program, call)
    elif cls.consumes == "program":
        run, info = program_solver_parameters(cls, call.run_parameters(), program)
        result = _as_result(cls, cls().run(program, **run), program)
        result.info.update(info)
    else:
        result = _as_result(cls, cls().run(problem, program, **call.run_parameters()), program)
    if cls.exact_partition_function and result.partition is None:
        raise PluginError(f"solver {cls.name!r} ({cls.__module__}) declares "
                          "exact_partition_function but returned no Result.partition")
    result.info.setdefault("status", "sampled")
    result.info.update(solver=cls.name, parameters=jsonable(call.given),
                       wall_time=time.perf_counter() - start)
    return result


def _sample_bqm(cls: type[Solver], program: BinaryProgram, call: SolverCall) -> Result:
    """A ``bqm`` solver's rounds: each gets the penalised BQM, with the program's schedule
    and warm start where the solver takes them and the caller left them out."""
    params = call.run_parameters()
    warm = cls.takes_initial_states

    def sample(part: BinaryProgram, bqm) -> Result:
        added = schedule_parameters(part, bqm, params, schedule=bool(cls.temperature_schedule),
                                    warm_cooling=cls.warm_start_cooling if warm else None,
                                    initial_states=warm)
        run = dict(params)
        if added.pop("initial_states", None) is not None:
            run["initial_state"] = part.warm_start
        run.update(added)
        return Result.from_sampleset(bqm_answer(cls, cls().run(bqm, **run)), part)

    return sample_penalised(program, requested_multipliers(call.resolved), sample)


def bqm_answer(cls: type[Solver], returned: Any) -> "dimod.SampleSet":
    """What a ``bqm`` solver's ``run`` returned, as the SampleSet it must be (a qvision
    Result is taken as its SampleSet)."""
    if isinstance(returned, Result):
        returned = returned.to_sampleset()
    if not isinstance(returned, dimod.SampleSet):
        raise PluginError(f"solver {cls.name!r} ({cls.__module__}) returned {type(returned).__name__} "
                          "from run; it must return a dimod.SampleSet")
    return returned


def _as_result(cls: type[Solver], returned: Any, program: BinaryProgram) -> Result:
    """What a ``program`` or ``problem`` solver's ``run`` returned, as a Result: a Result
    itself, or a dimod SampleSet of the program's variables."""
    if isinstance(returned, Result):
        return returned
    if isinstance(returned, dimod.SampleSet):
        return Result.from_sampleset(returned, program)
    raise PluginError(f"solver {cls.name!r} ({cls.__module__}) returned {type(returned).__name__} "
                      "from run; it must return a qvision.Result (or a dimod.SampleSet of the program's variables)")
