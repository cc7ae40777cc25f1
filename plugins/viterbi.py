"""``viterbi``: the exact MAP of any chain-structured problem by dynamic programming.

A family opts in by giving its problems a ``chain()`` method that returns a
:class:`qvision.program.chain.Chain` whose candidates are the compiled program's variables, in
order (the lane HMM, the referee-signal fusion). The solver reads only the chain
(``reads_program = False``): with a ``variable_labels()`` method too, ``qvision.solve``
compiles no program unless something after the solver reads it. The solver is linear in the chain's
length; ``paths > 1`` returns the N best paths (list Viterbi), best first, and the
result carries the chain's exact partition function, so ``boltzmann`` after it gives the
forward–backward posterior.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from qvision.params import Int
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver
from qvision.program import BinaryProgram
from qvision.program.chain import Chain

__all__ = ["ChainProblem", "ViterbiSolver", "ChainPartition"]


class ChainProblem(Protocol):
    """What ``viterbi`` reads of a problem."""

    def chain(self) -> Chain:
        """The problem as a chain over its program's variables, in their order."""


class ChainPartition:
    """The exact partition function of a chain, for ``boltzmann``."""

    def __init__(self, chain: Chain):
        self.chain = chain

    def log_partition(self, temperature: float, distinct: bool = False) -> float:
        return self.chain.log_partition(temperature)


class ViterbiSolver(Solver):
    """Exact MAP path of a chain-structured problem, linear in its length; ``paths > 1``
    returns the N best (list Viterbi)."""

    name = "viterbi"
    consumes = "problem"
    problem_types = ("chain-structured",)  # any problem with a chain() method (takes_problem)
    summary = "exact Viterbi decoding of a chain-structured problem (an HMM; N best paths by list Viterbi)"
    exact_partition_function = True
    sample_count_parameter = "paths"
    reads_program = False
    parameters = {"paths": Int(1, low=1, doc="how many of the best paths to return, best first")}

    @classmethod
    def takes_problem(cls, problem: Any) -> bool:
        return callable(getattr(problem, "chain", None))

    def run(self, problem: ChainProblem, program: BinaryProgram, *, paths: int) -> Result:
        chain = problem.chain()
        if paths == 1:  # plain Viterbi: a third of list Viterbi's time for one path
            best, best_cost = chain.viterbi()
            choice, cost = best[None], np.array([best_cost])
        else:
            choice, cost = chain.best_paths(paths)
        # A path's cost is its objective (unary plus transition costs) and every path is
        # feasible (one candidate per step, allowed transitions only), so the program is not
        # read: qvision.solve need not compile it (reads_program).
        samples = chain.encode(choice)
        result = Result(list(program.variables), samples, cost, cost.copy(), np.ones(len(cost), dtype=bool),
                        np.ones(len(cost), dtype=np.int64), {"status": "optimal", "path_costs": cost.tolist()})
        result.partition = ChainPartition(chain)
        return result


@hookimpl
def register_solvers(register):
    register(ViterbiSolver)
