"""Size guards: refuse hopeless work quickly, before compiling, with an estimate and a way out.

A problem estimates its size (:meth:`Problem.size_estimate`) without building anything; a
solver's :meth:`Solver.check_size` compares that (or the compiled program's exact size)
with what it can do, and raises :class:`BudgetError` naming the estimate and what to do.
"""

from __future__ import annotations

from dataclasses import dataclass

from qvision.errors import BudgetError

__all__ = ["ProblemSize", "BudgetError", "magnitude", "duration", "check_annealing_size", "annealing_seconds",
           "check_bqm_memory"]

# Simulated annealing visits about this many variables-or-couplings a second on one core of these
# machines (dwave-samplers, 900 variables and 270,000 couplings: 0.31 s a read of 2000 sweeps).
# (measured: docs/guide/defaults.md)
ANNEALING_VISITS_PER_SECOND = 1.5e9
BQM_BYTES_PER_COUPLING = 32
MAX_BQM_BYTES = 8 * 2**30


@dataclass(frozen=True)
class ProblemSize:
    """Variables and couplings of the penalised BQM, and the feasible states an exact
    enumeration would visit (``None`` where unknown)."""

    variables: int
    couplings: int
    feasible_states: int | None = None
    items: int | None = None  # domain items (points, detections), for problem solvers

    @classmethod
    def of(cls, program) -> "ProblemSize":
        """The size of a compiled program: couplings counted as the objective's plus every
        pair within a penalty row (an upper bound: the two can coincide)."""
        space = program.feasible_space
        rows = program.eq_matrix
        row_pairs = int(sum(c * (c - 1) // 2 for c in (rows != 0).sum(axis=1).A1)) if rows.shape[0] else 0
        return cls(program.num_variables,
                   int(program.couplings.nnz) + row_pairs + len(program.exclusions),
                   space.count() if space is not None else None)


def magnitude(count: int | float) -> str:
    """A count a person can read, however large (``1,234,567`` or ``about 10^2380``)."""
    if isinstance(count, int) and count >= 10**15:
        return f"about 10^{len(str(count)) - 1}"
    if isinstance(count, float) and count >= 1e15:
        return f"about {count:.1e}"
    return f"{int(count):,}"


def duration(seconds: float) -> str:
    """``seconds`` as the unit a person would say."""
    for unit, size in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_bqm_memory(solver: str, size: ProblemSize) -> None:
    """Refuse a BQM that would not fit in memory."""
    memory = size.couplings * BQM_BYTES_PER_COUPLING
    if memory > MAX_BQM_BYTES:
        raise BudgetError(
            f"{solver}: the BQM of {magnitude(size.variables)} variables and "
            f"{magnitude(size.couplings)} couplings needs about {memory / 2**30:.0f} GiB; shrink "
            "the problem, or use a solver that works on the problem itself (a classical baseline)")


def annealing_seconds(variables: int, couplings: int, reads: int, sweeps: int) -> float:
    """Estimated seconds of simulated annealing (a lower estimate on small sparse models,
    where the per-variable work dominates)."""
    return reads * sweeps * (variables + couplings) / ANNEALING_VISITS_PER_SECOND


def check_annealing_size(solver: str, size: ProblemSize, reads: int, sweeps: int,
                         budget_seconds: float) -> None:
    """Refuse an annealing run whose BQM would not fit in memory, or whose estimated time
    exceeds ``budget_seconds``."""
    check_bqm_memory(solver, size)
    seconds = annealing_seconds(size.variables, size.couplings, reads, sweeps)
    if seconds > budget_seconds:
        raise BudgetError(
            f"{solver}: {reads} reads of {sweeps} sweeps over {magnitude(size.variables)} "
            f"variables and {magnitude(size.couplings)} couplings would take about "
            f"{duration(seconds)} (estimate), more than budget_seconds={budget_seconds:g}; lower "
            "num_reads or num_sweeps, raise budget_seconds if you can wait, or use a MIQP solver "
            "or a classical baseline")
