"""What a solver returns: samples with their energies, objectives and feasibility."""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from qvision.program.binary_program import BinaryProgram, Multipliers

if TYPE_CHECKING:
    import dimod

__all__ = ["Result", "PartitionFunction"]


class PartitionFunction(Protocol):
    """The exact partition function over a program's feasible set, from an exact solver.

    Solvers that declare ``exact_partition_function = True`` attach one to their Result, so
    a post-processor can ask for ``log Z`` at any temperature without knowing the solver.

    Examples
    --------
    >>> import math, qvision
    >>> program = qvision.BinaryProgram(["a", "b"], linear=[0.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> z = qvision.solve(program, solver="exhaustive").result.partition
    >>> math.isclose(z.log_partition(1.0), math.log(1 + math.e))  # states (1,0) and (0,1)
    True
    """

    def log_partition(self, temperature: float, distinct: bool = False) -> float:
        """``log Σ_{z feasible} exp(−objective(z) / T)``; ``distinct`` counts each symmetry
        orbit (e.g. a relabelling of equal-size clusters) once."""


@dataclass
class Result:
    """Samples from one solver run, in the variable order of their program.

    Attributes
    ----------
    variables : list of hashable
        Column labels of ``samples``.
    samples : (m, n) uint8 array
        One binary sample per row.
    energies : (m,) array
        The energy the solver minimised (penalised energy for samplers, the objective for
        constrained solvers).
    objectives : (m,) array
        The program's objective, without penalty.
    feasible : (m,) bool array
        Whether each sample satisfies every constraint row.
    num_occurrences : (m,) int array
        How many reads returned each row.
    info : dict
        Solver name, parameters, timings, ``status`` (``optimal``, ``sampled``,
        ``time_limit``, ...) and solver-specific facts.
    partition : PartitionFunction or None
        The exact partition function, from solvers that declare it.

    Examples
    --------
    >>> import qvision
    >>> program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> result = Result.from_samples(program, [[0, 1], [1, 1]])
    >>> result.objectives.tolist(), result.feasible.tolist(), result.best_index
    ([-1.0, 0.0], [True, False], 0)
    """

    variables: list[Hashable]
    samples: np.ndarray
    energies: np.ndarray
    objectives: np.ndarray
    feasible: np.ndarray
    num_occurrences: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)
    partition: PartitionFunction | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_samples(cls, program: BinaryProgram, samples, *, energies=None,
                     multipliers: Multipliers = None, num_occurrences=None,
                     info: dict | None = None) -> "Result":
        """Evaluate samples (in program order) against ``program``.

        ``energies`` defaults to the objective plus the penalty at ``multipliers``, or to
        the objective alone when no multipliers are given (constrained solvers).
        """
        z = program.as_samples(samples)
        objectives = program.objective(z)
        if energies is None:
            energies = objectives if multipliers is None else (
                objectives + program.penalty(z, multipliers))
        counts = np.ones(len(z), dtype=np.int64) if num_occurrences is None else np.asarray(
            num_occurrences, dtype=np.int64)
        return cls(list(program.variables), z.astype(np.uint8), np.asarray(energies, dtype=float),
                   objectives, program.is_feasible(z), counts, dict(info or {}))

    @classmethod
    def from_sampleset(cls, sampleset: "dimod.SampleSet", program: BinaryProgram,
                       info: dict | None = None) -> "Result":
        """Read a :class:`dimod.SampleSet` (binary or spin) of ``program``'s variables.

        The sampler's own energies are kept; variables the program does not know (slack or
        auxiliary variables) are dropped.
        """
        import dimod

        if sampleset.vartype is dimod.SPIN:
            sampleset = sampleset.change_vartype(dimod.BINARY, inplace=False)
        record = sampleset.record
        samples = program.reorder(record.sample, list(sampleset.variables))
        merged = {**sampleset.info, **(info or {})}
        return cls.from_samples(program, samples, energies=record.energy,
                                num_occurrences=record.num_occurrences, info=merged)

    def to_sampleset(self) -> "dimod.SampleSet":
        """This result as a :class:`dimod.SampleSet`.

        ``objective`` and ``is_feasible`` travel as extra data vectors, ``info`` as info.
        """
        import dimod

        return dimod.SampleSet.from_samples(
            (self.samples, self.variables), dimod.BINARY, energy=self.energies,
            num_occurrences=self.num_occurrences, info=dict(self.info),
            objective=self.objectives, is_feasible=self.feasible, sort_labels=False)

    # ------------------------------------------------------------------ summaries
    @property
    def num_samples(self) -> int:
        return len(self.samples)

    @property
    def num_reads(self) -> int:
        return int(self.num_occurrences.sum())

    @property
    def feasible_fraction(self) -> float:
        """Share of reads (weighted by occurrences) that are feasible."""
        total = self.num_reads
        return float(self.num_occurrences[self.feasible].sum() / total) if total else 0.0

    @property
    def best_index(self) -> int | None:
        """Row of the feasible sample with the lowest objective, or ``None``."""
        rows = np.flatnonzero(self.feasible)
        if not len(rows):
            return None
        return int(rows[np.argmin(self.objectives[rows])])

    def extended(self, other: "Result", info: dict | None = None) -> "Result":
        """This result's rows followed by ``other``'s (same variables), with ``info``
        (default: this result's). Both must carry energies at the same multipliers."""
        if list(other.variables) != list(self.variables):
            raise ValueError("results of different variables cannot be joined")
        return Result(list(self.variables), np.vstack([self.samples, other.samples]),
                      np.concatenate([self.energies, other.energies]),
                      np.concatenate([self.objectives, other.objectives]),
                      np.concatenate([self.feasible, other.feasible]),
                      np.concatenate([self.num_occurrences, other.num_occurrences]),
                      dict(self.info if info is None else info), self.partition)

    def aggregate(self) -> "Result":
        """Merge identical samples, summing their occurrences; rows sorted by energy."""
        unique, inverse = np.unique(self.samples, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        first = np.full(len(unique), len(self.samples))
        np.minimum.at(first, inverse, np.arange(len(self.samples)))
        counts = np.bincount(inverse, weights=self.num_occurrences, minlength=len(unique))
        order = np.argsort(self.energies[first], kind="stable")
        pick = first[order]
        return Result(list(self.variables), unique[order], self.energies[pick],
                      self.objectives[pick], self.feasible[pick],
                      counts[order].astype(np.int64), dict(self.info), self.partition)

    def __repr__(self) -> str:
        best = self.best_index
        best_text = "no feasible sample" if best is None else f"best objective {self.objectives[best]:.6g}"
        return (f"Result({self.num_samples} samples of {len(self.variables)} variables, "
                f"{self.feasible_fraction:.1%} feasible, {best_text}, "
                f"solver={self.info.get('solver')!r}, status={self.info.get('status')!r})")

