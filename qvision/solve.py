"""``qvision.solve``: compile a problem, run a solver by name, apply post-processors."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from .errors import UnknownNameError
from .jsonable import jsonable
from .problem import Problem
from .program import BinaryProgram
from .registry import get_postprocessor, get_solver
from .solution import Solution

__all__ = ["solve", "run_solver"]


def run_solver(program: BinaryProgram, problem: Problem | None, solver: str,
               params: Mapping[str, Any]):
    """Run the solver ``solver`` on an already compiled program; return its Result."""
    cls = get_solver(solver)
    cls.check_parameters(params)
    cls.check_problem(problem)
    cls.require()
    start = time.perf_counter()
    result = cls().run(program, problem, **params)
    wall = time.perf_counter() - start
    result.info.setdefault("status", "sampled")
    result.info.update(solver=solver, parameters=jsonable(dict(params)), wall_time=wall)
    return result


def solve(problem: Problem | BinaryProgram, solver: str = "exhaustive", *,
          post: Sequence[str] | str | None = None,
          post_params: Mapping[str, Mapping[str, Any]] | None = None,
          **params: Any) -> Solution:
    """Solve a declared problem (or a bare :class:`BinaryProgram`) with a named solver.

    Parameters
    ----------
    problem : Problem or BinaryProgram
        What to solve.
    solver : str
        A name from :func:`qvision.solvers`.
    post : str or sequence of str, optional
        Post-processors (names from :func:`qvision.postprocessors`) applied in order.
    post_params : mapping, optional
        Parameters per post-processor, e.g. ``{"maxset": {"p_min": 0.9}}``.
    **params
        The solver's parameters; an unknown one raises an error listing the valid ones.

    Returns
    -------
    Solution
    """
    if isinstance(problem, BinaryProgram):
        program, declared = problem, None
    else:
        declared = problem
        start = time.perf_counter()
        program = problem.compile()
        compile_time = time.perf_counter() - start
    result = run_solver(program, declared, solver, params)
    if declared is not None:
        result.info["compile_time"] = compile_time
    solution = Solution(declared, program, result)

    names = [post] if isinstance(post, str) else list(post or ())
    post_params = dict(post_params or {})
    unused = set(post_params) - set(names)
    if unused:
        raise UnknownNameError("post_params key", sorted(unused)[0], names,
                               "post_params is keyed by the names given in post=")
    for name in names:
        cls = get_postprocessor(name)
        options = dict(post_params.get(name, {}))
        cls.check_parameters(options)
        cls.require()
        solution = cls().run(solution, solver=solver, solver_params=dict(params), **options)
    return solution
