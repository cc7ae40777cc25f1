"""The posterior over distinct feasible solutions: a type post-processors share.

A post-processor that makes one (``boltzmann``) stores it as its extra; one that consumes
one (``maxset``) finds it with ``solution.extra_of_type(Posterior)``, so neither imports
the other.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Posterior"]


@dataclass
class Posterior:
    """Posterior over the distinct feasible solutions, most probable first.

    Attributes
    ----------
    samples : (m, n) array — one representative sample per distinct solution.
    objectives : (m,) array
    energies : (m,) array — the data energy ``E(X|Z)`` of each solution.
    probabilities : (m,) array — ``exp(−E) / A``; sums to 1 when ``exact`` is false.
    log_partition : float — ``log A``.
    exact : bool — whether ``A`` sums over the whole feasible set (an exact solver's
        partition function) or only over the sampled solutions.
    marginals : array — per-item probability of agreeing with the MAP answer (per point for
        clustering, per variable otherwise).

    Examples
    --------
    >>> import numpy as np, qvision
    >>> from qvision.problems import BalancedKMeans
    >>> problem = BalancedKMeans(np.array([[0.0, 0], [0, 1], [5, 0], [5, 1]]), sizes=(2, 2))
    >>> posterior = qvision.solve(problem, solver="exhaustive", post="boltzmann").posterior
    >>> posterior.exact, bool(np.isclose(posterior.probabilities.sum(), 1.0)), posterior.reliable
    (True, True, True)
    """

    samples: np.ndarray
    objectives: np.ndarray
    energies: np.ndarray
    probabilities: np.ndarray
    log_partition: float
    exact: bool
    marginals: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def map_probability(self) -> float:
        return float(self.probabilities[0]) if len(self.probabilities) else 0.0

    @property
    def reliable(self) -> bool:
        """Whether the sample behind it can be trusted (see the ``boltzmann`` plugin's
        ``sample_reliability``); exact posteriors always are."""
        return bool(self.exact or self.info.get("reliable", True))

    @property
    def covered_mass(self) -> float:
        """Posterior mass of the solutions listed (1 unless ``exact`` and some are missing)."""
        return float(self.probabilities.sum())

    def alternatives(self, problem=None) -> Iterator[tuple[Any, float]]:
        """``(answer, posterior)`` pairs, from the most to the least probable."""
        for sample, probability in zip(self.samples, self.probabilities):
            yield (sample if problem is None else problem.decode(sample)), float(probability)
