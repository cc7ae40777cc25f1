"""A solved problem: the raw result together with its decoded best answer."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .program import BinaryProgram
from .result import Result

__all__ = ["Solution"]


@dataclass
class Solution:
    """The outcome of :func:`qvision.solve`.

    Attributes
    ----------
    problem : Problem or None
        The declared problem (``None`` when a bare program was solved).
    program : BinaryProgram
        What the problem compiled to.
    result : Result
        Every sample the solver returned.
    """

    problem: Any
    program: BinaryProgram
    result: Result
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """Whether any returned sample satisfies every constraint."""
        return self.result.best_index is not None

    @property
    def best_sample(self) -> np.ndarray | None:
        """The feasible sample with the lowest objective, or ``None``."""
        index = self.result.best_index
        return None if index is None else self.result.samples[index]

    @cached_property
    def best(self) -> Any:
        """The decoded best feasible answer, or ``None`` when no sample is feasible.

        Nothing is invented: without a feasible sample there is no answer.
        """
        sample = self.best_sample
        if sample is None:
            return None
        return sample if self.problem is None else self.problem.decode(sample)

    @property
    def objective(self) -> float | None:
        """Objective of :attr:`best`, or ``None`` when no sample is feasible."""
        index = self.result.best_index
        return None if index is None else float(self.result.objectives[index])

    @property
    def info(self) -> dict[str, Any]:
        return self.result.info

    @property
    def posterior(self):
        """The :class:`~qvision.posterior.Posterior` the ``boltzmann`` post-processor made."""
        return self.extras.get("posterior")

    @property
    def probability(self) -> float | None:
        """Posterior probability of :attr:`best` (after ``boltzmann``), else ``None``."""
        posterior = self.posterior
        return None if posterior is None or self.best is None else posterior.map_probability

    def alternatives(self):
        """``(answer, posterior)`` pairs, from the most to the least probable (``boltzmann``)."""
        from .errors import QvisionError
        from .posterior import alternatives

        if self.posterior is None:
            raise QvisionError("no posterior: solve with post=['boltzmann'] first")
        return alternatives(self.posterior, self.problem)

    @property
    def maxset(self):
        """The :class:`~qvision.posterior.Maxset` of the ``maxset`` post-processor."""
        return self.extras.get("maxset")

    @property
    def message(self) -> str:
        """One line saying what was found."""
        solver = self.result.info.get("solver", "solver")
        if self.feasible:
            return (f"{solver}: best feasible objective {self.objective:.6g} "
                    f"({self.result.feasible_fraction:.1%} of {self.result.num_reads} reads feasible)")
        return (f"{solver}: no feasible sample among {self.result.num_reads} reads; raise the "
                "penalty multipliers or the number of reads, or use an exact solver")

    def __repr__(self) -> str:
        return f"Solution({self.message})"
