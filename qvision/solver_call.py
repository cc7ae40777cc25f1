"""Call a solver on what it consumes and read its answer back into a :class:`~qvision.Result`.

A ``program`` solver gets the program and a ``problem`` solver the problem and the
program; both are run here, in full (:func:`run_direct`). A ``bqm`` solver needs
penalties and a schedule first, which :mod:`qvision.dispatch` adds through the
:class:`~qvision.composite.PenaltyComposite` before it comes to :func:`finish` here.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from .errors import PluginError
from .jsonable import jsonable
from .multipliers import multiplier_summary
from .program import BinaryProgram
from .result import Result
from .solver import Solver

__all__ = ["as_result", "call_direct", "finish", "prepare", "run_direct"]


def as_result(cls: type[Solver], returned: Any, program: BinaryProgram) -> Result:
    """What ``cls.run`` returned as a Result: a Result itself, or a dimod SampleSet."""
    if isinstance(returned, Result):  # before importing dimod: 0.3 s a MIQP solve need not pay
        return returned
    import dimod

    if isinstance(returned, dimod.SampleSet):
        return Result.from_sampleset(returned, program)
    raise PluginError(
        f"solver {cls.name!r} ({cls.__module__}) returned {type(returned).__name__} from run; "
        "it must return a qvision.Result (or a dimod.SampleSet of the program's variables)")


def call_direct(cls: type[Solver], program: BinaryProgram, problem, params: dict[str, Any]) -> Result:
    """Run a ``program`` or ``problem`` solver with its resolved ``params``."""
    run_params = {k: v for k, v in params.items() if k in cls.run_parameters()}
    if cls.consumes == "program":
        if isinstance(run_params.get("multipliers"), str):  # 'auto' or 'provable'
            run_params["multipliers"] = None  # exact search ranks infeasible states by the bound
        result = as_result(cls, cls().run(program, **run_params), program)
        if cls.supports_multipliers and run_params.get("multipliers") is not None:
            result.info["multipliers"] = multiplier_summary(
                program.multiplier_vector(run_params["multipliers"]))
        return result
    return as_result(cls, cls().run(problem, program, **run_params), program)


def finish(cls: type[Solver], result: Result, params: Mapping[str, Any], start: float) -> Result:
    """Check the solver's declared promises and stamp ``result.info`` (solver, parameters, time)."""
    if cls.exact_partition_function and result.partition is None:
        raise PluginError(f"solver {cls.name!r} ({cls.__module__}) declares "
                          "exact_partition_function but returned no Result.partition")
    result.info.setdefault("status", "sampled")
    result.info.update(solver=cls.name, parameters=jsonable(dict(params)),
                       wall_time=time.perf_counter() - start)
    return result


def prepare(cls: type[Solver], problem, params: Mapping[str, Any],
            resolved: Mapping[str, Any] | None) -> dict[str, Any]:
    """``params`` checked against the solver's declarations (or the caller's ``resolved``),
    the problem checked against its types and the solver's extra checked, before any work."""
    resolved = cls.resolve_parameters(params) if resolved is None else dict(resolved)
    cls.check_problem(problem)
    cls.require()
    return resolved


def run_direct(program: BinaryProgram, problem, cls: type[Solver], params: Mapping[str, Any],
               resolved: Mapping[str, Any] | None = None) -> Result:
    """The whole solve of a ``program`` or ``problem`` solver: checks, run, stamp."""
    resolved = prepare(cls, problem, params, resolved)
    start = time.perf_counter()
    return finish(cls, call_direct(cls, program, problem, resolved), params, start)
