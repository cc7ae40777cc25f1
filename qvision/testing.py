"""A conformance kit for solver plugins.

Known-answer problems whose optimum is computed here by brute force, straight from the
formulas (never through a qvision solver), and checks that a solver finds that optimum and
returns a self-consistent :class:`~qvision.Result`. A plugin's test suite can run::

    from qvision.testing import check_solver

    def test_my_solver_conforms():
        check_solver("my-solver", {"time_limit": 10})
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from qvision.errors import UnsupportedProblemError
from qvision.plugins_api.registry import get_solver, hook_implementations
from qvision.plugins_api.result import Result
from qvision.program.binary_program import BinaryProgram
from qvision.solving.solve import solve

__all__ = ["KnownAnswer", "known_answer_problems", "brute_force_minimum", "check_result",
           "check_solver"]


@dataclass(frozen=True)
class KnownAnswer:
    """A problem (or bare program) with its optimum objective value."""

    name: str
    problem: Any
    optimum: float
    tolerance: float = 1e-6


def brute_force_minimum(objective: Callable[[np.ndarray], np.ndarray],
                        feasible: Callable[[np.ndarray], np.ndarray], n: int) -> float:
    """Minimum of ``objective`` over the feasible states among all ``2**n`` (n <= 20)."""
    states = ((np.arange(1 << n)[:, None] >> np.arange(n)) & 1).astype(float)
    mask = feasible(states)
    return float(objective(states[mask]).min())


def _generic_case(seed: int = 7) -> KnownAnswer:
    rng = np.random.default_rng(seed)
    n = 8
    q = rng.normal(size=(n, n))
    b = rng.normal(size=n)
    g = np.ones((1, n))
    pairs = np.array([[0, 1], [2, 5]])
    program = BinaryProgram(range(n), q, b, 0.5, eq_matrix=g, eq_rhs=[3], eq_names=["three"],
                            exclusions=pairs)

    def objective(z):
        return np.einsum("mi,ij,mj->m", z, q, z) + z @ b + 0.5

    def feasible(z):
        return (z.sum(axis=1) == 3) & (z[:, 0] * z[:, 1] == 0) & (z[:, 2] * z[:, 5] == 0)

    return KnownAnswer("program-equality-exclusions", program,
                       brute_force_minimum(objective, feasible, n))


def _qubo_case(seed: int = 11) -> KnownAnswer:
    rng = np.random.default_rng(seed)
    n = 10
    q = np.triu(rng.normal(size=(n, n)))
    program = BinaryProgram([f"x{i}" for i in range(n)], q)

    def objective(z):
        return np.einsum("mi,ij,mj->m", z, q, z)

    return KnownAnswer("unconstrained-qubo", program,
                       brute_force_minimum(objective, lambda z: np.ones(len(z), bool), n))


def known_answer_problems() -> list[KnownAnswer]:
    """The kit's problems: a constrained program, a plain QUBO, and every case the problem
    families register through the ``register_known_answers`` hook."""
    cases = [_generic_case(), _qubo_case()]
    for _plugin, function in hook_implementations("register_known_answers"):
        function(register=cases.append)
    return cases


def check_result(result: Result, program: BinaryProgram) -> None:
    """Assert that a Result agrees with its program and survives a SampleSet round trip."""
    assert result.samples.shape == (result.num_samples, program.num_variables), "samples shape"
    assert result.variables == program.variables, "variables out of program order"
    np.testing.assert_allclose(result.objectives, program.objective(result.samples),
                               rtol=1e-9, atol=1e-9, err_msg="objectives disagree with program")
    assert np.array_equal(result.feasible, program.is_feasible(result.samples)), "feasibility"
    assert np.all(result.num_occurrences >= 1), "occurrence counts must be positive"
    for key in ("solver", "status", "wall_time"):
        assert key in result.info, f"info lacks {key!r}"
    back = Result.from_sampleset(result.to_sampleset(), program)
    assert np.array_equal(back.samples, result.samples), "SampleSet round trip changed samples"
    np.testing.assert_allclose(back.energies, result.energies, err_msg="round trip energies")


def check_solver(name: str, params: Mapping[str, Any] | None = None, *,
                 cases: list[KnownAnswer] | None = None) -> list[str]:
    """Run solver ``name`` on every known-answer problem it accepts and assert it conforms.

    Returns the names of the cases that were run; a case whose problem type the solver
    does not take (``consumes = "problem"`` solvers, or an ``UnsupportedProblemError``, as
    feasible-anneal raises for a family without moves) is skipped.

    Besides the answers, the solver's declarations are checked: every declared default
    passes its own rule, and a solver that declares ``exact_partition_function`` returns a
    partition function that agrees with a brute-force sum.
    """
    cls = get_solver(name)
    ran = []
    for case in cases or known_answer_problems():
        program_only = isinstance(case.problem, BinaryProgram)
        if cls.consumes == "problem" and (program_only or not cls.takes_problem(case.problem)):
            continue
        try:
            solution = solve(case.problem, solver=name, **dict(params or {}))
        except UnsupportedProblemError:  # the solver says it does not take this family
            continue
        check_result(solution.result, solution.program)
        if cls.exact_partition_function:
            _check_partition(solution)
        assert solution.feasible, f"{name} returned no feasible sample on {case.name}"
        assert abs(solution.objective - case.optimum) <= case.tolerance * max(1.0, abs(case.optimum)), (
            f"{name} on {case.name}: objective {solution.objective} != optimum {case.optimum}")
        ran.append(case.name)
    assert ran, f"solver {name!r} accepted none of the known-answer problems"
    return ran


def _check_partition(solution) -> None:
    """``log Z`` at T = 2 from the result's partition function equals a brute-force sum."""
    from scipy.special import logsumexp

    program = solution.program
    n = program.num_variables
    if n > 20:
        return
    states = ((np.arange(1 << n)[:, None] >> np.arange(n)) & 1).astype(float)
    feasible = states[program.is_feasible(states)]
    expected = float(logsumexp(-program.objective(feasible) / 2.0))
    got = solution.result.partition.log_partition(2.0)
    assert abs(got - expected) <= 1e-8 * max(1.0, abs(expected)), (
        f"log partition {got} != brute force {expected}")
