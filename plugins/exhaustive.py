"""``exhaustive``: exact search over the feasible set, or over all 2**n states."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import logsumexp

from qvision.budget import ProblemSize, magnitude
from qvision.errors import StateBudgetError
from qvision.hookspecs import hookimpl
from qvision.params import Bool, Float, Int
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


def _check_states(count: int, max_states: int, what: str) -> None:
    if count > max_states:
        raise StateBudgetError(
            f"exhaustive search would visit {magnitude(count)} {what}, more than "
            f"max_states={magnitude(max_states)}; pass a larger max_states if you can wait, or "
            "use a sampler (neal) or a MIQP solver (scip, gurobi)")


class Enumeration:
    """One exact pass over a program: its feasible space when the problem supplies one,
    else all ``2**n`` states. Also the :class:`~qvision.result.PartitionFunction` of the
    Result, so ``log Z`` at another temperature is one more pass, asked for by whoever
    needs it."""

    def __init__(self, program: BinaryProgram, *, use_structure: bool, max_states: int,
                 chunk_size: int):
        self.program = program
        self.space = program.feasible_space if use_structure else None
        self.chunk_size = chunk_size
        if self.space is not None:
            self.visited, self.symmetry, what = self.space.count(), self.space.symmetry, "feasible states"
        else:
            self.visited, self.symmetry, what = 1 << program.num_variables, 1, "states (2**n)"
        _check_states(self.visited, max_states, what)
        self._log_partition: dict[float, float] = {}

    @property
    def mode(self) -> str:
        return "all-states" if self.space is None else "feasible-space"

    def chunks(self):
        """``(states, objectives, feasible mask or None when all are feasible)`` per chunk."""
        program = self.program
        if self.space is not None:
            for chunk in self.space.chunks(self.chunk_size):
                yield chunk, program.objective(chunk), None
        else:
            for chunk in _bit_chunks(program.num_variables, self.chunk_size):
                yield chunk, program.objective(chunk), program.is_feasible(chunk)

    def remember(self, temperature: float, log_terms: list[float]) -> float:
        log_z = float(logsumexp(log_terms)) + math.log(self.symmetry) if log_terms else -math.inf
        self._log_partition[float(temperature)] = log_z
        return log_z

    def log_partition(self, temperature: float, distinct: bool = False) -> float:
        """``log Σ_{z feasible} exp(−objective(z)/T)`` (one more pass at a new ``T``)."""
        temperature = float(temperature)
        if temperature not in self._log_partition:
            terms = [logsumexp(-objective[mask] / temperature if mask is not None
                               else -objective / temperature)
                     for _, objective, mask in self.chunks() if mask is None or mask.any()]
            self.remember(temperature, terms)
        log_z = self._log_partition[temperature]
        return log_z - math.log(self.symmetry) if distinct else log_z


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
    supports_multipliers = True   # they rank infeasible states in the 2**n search
    exact_partition_function = True
    sample_count_parameter = "num_samples"
    parameters = {
        "num_samples": Int(10, low=1, doc="how many lowest-energy states to return"),
        "temperature": Float(1.0, low=0, low_open=True, doc="T of the reported log partition"),
        "max_states": Int(1 << 24, low=1, doc="refuse when more states would be visited"),
        "chunk_size": Int(1 << 16, low=1, doc="states evaluated per matrix product"),
        "use_structure": Bool(True, doc="False forces the 2**n search over a feasible space"),
    }

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        if params["use_structure"] and size.feasible_states is not None:
            _check_states(size.feasible_states, params["max_states"], "feasible states")
        else:
            _check_states(1 << size.variables, params["max_states"], "states (2**n)")

    def run(self, program: BinaryProgram, *, num_samples: int, temperature: float,
            max_states: int, chunk_size: int, use_structure: bool, multipliers) -> Result:
        enumeration = Enumeration(program, use_structure=use_structure, max_states=max_states,
                                  chunk_size=chunk_size)
        lam = program.multiplier_vector(multipliers) if (
            enumeration.space is None and program.penalty_rows) else None
        lowest = _Lowest(num_samples)
        log_terms = []
        num_feasible = 0
        for chunk, objective, feasible in enumeration.chunks():
            energy = objective if lam is None else objective + program.penalty(chunk, lam)
            lowest.offer(chunk, energy)
            if feasible is None:
                num_feasible += len(chunk) * enumeration.symmetry
                log_terms.append(logsumexp(-objective / temperature))
            else:
                num_feasible += int(feasible.sum())
                if feasible.any():
                    log_terms.append(logsumexp(-objective[feasible] / temperature))
        log_z = enumeration.remember(temperature, log_terms)
        samples, energies = lowest.sorted()
        info = {
            "status": "optimal",
            "mode": enumeration.mode,
            "num_states_visited": enumeration.visited,
            "num_feasible": num_feasible,
            "symmetry": enumeration.symmetry,
            "temperature": temperature,
            "log_partition": log_z,
            "log_partition_distinct": log_z - math.log(enumeration.symmetry),
        }
        result = Result.from_samples(program, samples, energies=energies, info=info)
        result.partition = enumeration
        return result


@hookimpl
def register_solvers(register):
    register(ExhaustiveSolver)
