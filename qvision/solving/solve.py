"""``qvision.solve``, the one solve pipeline: the parameters checked once, the size guarded,
the problem compiled, the solver run on what it consumes, the post-processors applied."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from qvision.errors import PluginError, UnknownNameError, ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.problem import Problem
from qvision.plugins_api.registry import get_postprocessor
from qvision.plugins_api.solution import Solution
from qvision.program.binary_program import BinaryProgram
from qvision.solving.deferred import DeferredProgram
from qvision.solving.resolve import Resolve
from qvision.solving.run import SolverCall, run_solver

__all__ = ["solve", "run_solver"]


def _post_chain(post, post_params) -> list[tuple[type, dict[str, Any]]]:
    """The post-processors with checked parameters, before any solving starts."""
    names = [post] if isinstance(post, str) else list(post or ())
    if not all(isinstance(name, str) for name in names):
        raise ValidationError("post", f"is {post!r}", 'give names from qvision.postprocessors(), e.g. post=["<name>"]')
    if post_params is not None and not isinstance(post_params, Mapping):
        raise ValidationError("post_params", f"is {post_params!r}, not a mapping",
                              'key it by post-processor name: {"<name>": {"<parameter>": value}}')
    post_params = dict(post_params or {})
    unused = set(post_params) - set(names)
    if unused:
        raise UnknownNameError("post_params key", sorted(unused)[0], names,
                               "post_params is keyed by the names given in post=")
    chain = []
    for name in names:
        cls = get_postprocessor(name)
        options = post_params.get(name, {})
        if not isinstance(options, Mapping):
            raise ValidationError(f"post_params[{name!r}]", f"is {options!r}",
                                  "give a mapping of parameter names to values")
        cls.require()
        chain.append((cls, cls.resolve_parameters(options)))
    return chain


def solve(problem: Problem | BinaryProgram, solver: str, *,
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
        The solver's parameters; an unknown name or an invalid value raises an error naming
        the parameter and the rule, before anything is compiled.

    Returns
    -------
    Solution

    Examples
    --------
    >>> import numpy as np, qvision
    >>> from qvision.problems import BalancedKMeans
    >>> problem = BalancedKMeans(np.array([[0.0, 0], [0, 1], [5, 0], [5, 1]]), sizes=(2, 2))
    >>> solution = qvision.solve(problem, solver="exhaustive", post="boltzmann")
    >>> solution.best.labels.tolist(), solution.objective, solution.feasible
    ([0, 0, 1, 1], 2.0, True)
    >>> solution.posterior.exact, bool(solution.posterior.probabilities[0] > 0.999)
    (True, True)

    A bare program solves too (``solution.best`` is then its sample):

    >>> program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> qvision.solve(program, solver="exhaustive").best.tolist()
    [0, 1]
    """
    if not isinstance(problem, (Problem, BinaryProgram)):
        raise ValidationError("problem", f"is {type(problem).__name__}, not a problem",
                              "pass a qvision Problem (a family's model object) or a BinaryProgram")
    if not isinstance(solver, str):
        raise ValidationError("solver", f"is {solver!r}, not a name", "pass a name from qvision.solvers()")
    call = SolverCall.checked(solver, params)  # the one check, before anything is compiled
    chain = _post_chain(post, post_params)
    program, declared, compile_time = _compiled(problem, call)
    solution = Solution(declared, program, run_solver(program, declared, _first_call(call, chain, program)))
    resolve = Resolve.bound(call, program, declared) if chain else None
    for post_cls, options in chain:
        solution = post_cls().run(solution, resolve, **options)
        resolve.preceding.append((post_cls, options))
        if not isinstance(solution, Solution):
            raise PluginError(f"post-processor {post_cls.name!r} ({post_cls.__module__}) returned "
                              f"{type(solution).__name__} from run; it must return a qvision.Solution")
    if isinstance(program, DeferredProgram):
        compile_time = program.compile_time or 0.0
    if compile_time is not None:  # on the final result, which a post-processor may have replaced
        solution.result.info["compile_time"] = compile_time
    return solution


def _compiled(problem: Problem | BinaryProgram, call: SolverCall):
    """``(program, declared problem or None, compile seconds or None)``, refusing hopeless
    work by the problem's size estimate before building anything, or else by the program's."""
    cls = call.solver
    if isinstance(problem, BinaryProgram):
        program, declared, compile_time, estimate = problem, None, None, None
    else:
        declared = problem
        estimate = problem.size_estimate()
        if estimate is not None:
            cls.check_size(estimate, call.resolved)
        if cls.reads_program:
            start = time.perf_counter()
            program = problem.compile()
            compile_time = time.perf_counter() - start
        else:  # built only if a post-processor or the caller reads it; a family that can
            # name its variables without compiling says so by an optional variable_labels()
            labels = getattr(problem, "variable_labels", None)
            program, compile_time = DeferredProgram(problem.compile, labels() if callable(labels) else None), None
    if estimate is None and cls.reads_program:  # no estimate given: measure
        cls.check_size(ProblemSize.of(program), call.resolved)
    return program, declared, compile_time


def _first_call(call: SolverCall, chain, program: BinaryProgram) -> SolverCall:
    """The first solve's call: the first post-processor may make it its own first step, with
    parameters of its choosing where the caller left them at their defaults."""
    if not chain:
        return call
    first_cls, options = chain[0]
    declarations = call.solver.declared_parameters()
    asked = first_cls.first_solve(program, options)
    return call.updated({k: v for k, v in asked.items()
                         if k in declarations and declarations[k].is_default(call.given.get(k))})
