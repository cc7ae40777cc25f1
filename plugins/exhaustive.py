"""``exhaustive``: exact search over the feasible set, or over all 2**n states."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import logsumexp

from qvision.errors import StateBudgetError, ValidationError
from qvision.hookspecs import hookimpl
from qvision.program import BinaryProgram
from qvision.result import Result
from qvision.solver import Solver


class _Lowest:
    """The ``k`` lowest-energy rows seen so far across chunks."""

    def __init__(self, k: int):
        self.k = k
        self.samples = None
        self.energies = np.empty(0)

    def offer(self, samples: np.ndarray, energies: np.ndarray) -> None:
        if self.samples is not None:
            samples = np.vstack([self.samples, samples])
            energies = np.concatenate([self.energies, energies])
        if len(energies) > self.k:
            keep = np.argpartition(energies, self.k - 1)[: self.k]
            samples, energies = samples[keep], energies[keep]
        self.samples, self.energies = samples, energies

    def sorted(self):
        order = np.argsort(self.energies, kind="stable")
        return self.samples[order], self.energies[order]


def _bit_chunks(n: int, chunk_size: int):
    powers = np.arange(n, dtype=np.int64)
    for lo in range(0, 1 << n, chunk_size):
        states = np.arange(lo, min(lo + chunk_size, 1 << n), dtype=np.int64)
        yield ((states[:, None] >> powers) & 1).astype(np.uint8)


class ExhaustiveSolver(Solver):
    """Exact solver. With a problem-supplied feasible space it visits only feasible states
    (for balanced k-means, one partition per relabelling orbit); otherwise all ``2**n``
    states in vectorised chunks. It returns the ``num_samples`` lowest-energy states and the
    exact log partition function ``log Σ_{z feasible} exp(−objective(z)/T)`` over every
    feasible assignment of the program's variables.
    """

    name = "exhaustive"
    consumes = "program"
    summary = "exact enumeration (feasible space when the problem exposes it, else 2**n states)"

    def run(self, program: BinaryProgram, problem=None, *, num_samples: int = 10,
            temperature: float = 1.0, max_states: int = 1 << 24, chunk_size: int = 1 << 16,
            multipliers=None, use_structure: bool = True) -> Result:
        """Enumerate.

        Parameters
        ----------
        num_samples : int
            How many lowest-energy states to return.
        temperature : float
            ``T`` of the reported log partition function.
        max_states : int
            Refuse (with :class:`StateBudgetError`) when more states would be visited.
        chunk_size : int
            States evaluated per matrix product.
        multipliers : optional
            Penalty multipliers ranking infeasible states in the ``2**n`` search (default:
            :meth:`BinaryProgram.default_multiplier`); unused over a feasible space.
        use_structure : bool
            Set ``False`` to force the ``2**n`` search even when a feasible space exists.
        """
        if num_samples < 1 or temperature <= 0 or chunk_size < 1:
            raise ValidationError("num_samples/temperature/chunk_size", "must be positive",
                                  "use num_samples >= 1, temperature > 0, chunk_size >= 1")
        space = program.feasible_space if use_structure else None
        lowest = _Lowest(num_samples)
        log_terms = []
        if space is not None:
            visited = space.count()
            self._check_budget(visited, max_states, "feasible states")
            symmetry = space.symmetry
            for chunk in space.chunks(chunk_size):
                objective = program.objective(chunk)
                lowest.offer(chunk, objective)
                log_terms.append(logsumexp(-objective / temperature))
            num_feasible = visited * symmetry
            mode = "feasible-space"
        else:
            n = program.num_variables
            visited = 1 << n
            self._check_budget(visited, max_states, "states (2**n)")
            lam = program.multiplier_vector(multipliers) if program.penalty_rows else None
            num_feasible, symmetry = 0, 1
            for chunk in _bit_chunks(n, chunk_size):
                objective = program.objective(chunk)
                feasible = program.is_feasible(chunk)
                energy = objective + (program.penalty(chunk, lam) if lam is not None else 0.0)
                lowest.offer(chunk, energy)
                num_feasible += int(feasible.sum())
                if feasible.any():
                    log_terms.append(logsumexp(-objective[feasible] / temperature))
            mode = "all-states"
        samples, energies = lowest.sorted()
        log_z = float(logsumexp(log_terms)) + math.log(symmetry) if log_terms else -math.inf
        info = {
            "status": "optimal",
            "mode": mode,
            "num_states_visited": visited,
            "num_feasible": num_feasible,
            "symmetry": symmetry,
            "temperature": temperature,
            "log_partition": log_z,
            "log_partition_distinct": log_z - math.log(symmetry),
        }
        return Result.from_samples(program, samples, energies=energies, info=info)

    @staticmethod
    def _check_budget(count: int, budget: int, what: str) -> None:
        if count > budget:
            raise StateBudgetError(
                f"exhaustive search would visit {count:.3g} {what}, more than "
                f"max_states={budget:.3g}; pass a larger max_states if you can wait, or use a "
                "sampler (neal) or a MIQP solver (scip, gurobi)")


@hookimpl
def register_solvers(register):
    register(ExhaustiveSolver)
