"""Samples into calibrated posteriors (thesis 7.3.3) and maximum pointsets (Algorithm 1)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import logsumexp

from .result import Result

__all__ = ["Posterior", "boltzmann_posterior", "Maxset", "maxset_search"]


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
    exact : bool — whether ``A`` sums over the whole feasible set (exhaustive) or only over
        the sampled solutions.
    marginals : array — per-item probability of agreeing with the MAP answer (per point for
        clustering, per variable otherwise).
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


def boltzmann_posterior(result: Result, problem, *, sigma: float = 1.0,
                        log_partition: float | None = None) -> Posterior:
    """Reweight the distinct feasible samples of ``result`` by ``exp(−E(X|Z))``.

    ``E`` is the problem's data energy: ``objective / problem.boltzmann_temperature(sigma)``
    (for balanced k-means the Gaussian negative log-likelihood of eq. 7.11). Solutions that
    ``problem.canonical`` maps to the same key (a relabelling of clusters) are one solution.
    ``log_partition`` (from an exact enumeration at the same temperature) replaces the sum
    over the sampled solutions.
    """
    rows = np.flatnonzero(result.feasible)
    samples = result.samples[rows]
    keys = problem.canonical(samples)
    _, first = np.unique(keys, axis=0, return_index=True)
    samples, objectives = samples[first], result.objectives[rows][first]
    energies = objectives / problem.boltzmann_temperature(sigma)
    order = np.argsort(energies, kind="stable")
    samples, objectives, energies = samples[order], objectives[order], energies[order]
    exact = log_partition is not None
    log_a = float(log_partition) if exact else float(logsumexp(-energies)) if len(energies) else 0.0
    probabilities = np.exp(-energies - log_a)
    marginals = problem.agreement_marginals(samples, probabilities) if len(samples) else np.zeros(0)
    return Posterior(samples, objectives, energies, probabilities, log_a, exact, marginals,
                     {"sigma": sigma, "distinct_solutions": int(len(samples))})


@dataclass
class Maxset:
    """A subset of items whose joint answer holds with probability ``probability``."""

    items: np.ndarray          # indices of the retained points (or variables)
    answer: np.ndarray         # their labels (or values) in the MAP solution's labelling
    probability: float
    steps: int
    reached: bool              # whether p_min was reached before the solutions ran out
    history: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"items": self.items.tolist(), "answer": self.answer.tolist(),
                "probability": self.probability, "steps": self.steps, "reached": self.reached}


def maxset_search(posterior: Posterior, problem, p_min: float = 0.9) -> Maxset:
    """Algorithm 1: intersect aligned solutions, most probable first, until ``p > p_min``."""
    current = problem.maxset_start(posterior.samples[0])
    p = float(posterior.probabilities[0])
    history = [{"probability": p, "items": int(np.sum(current >= 0))}]
    i = 1
    while p <= p_min and i < len(posterior.samples):
        current = problem.maxset_intersect(current, posterior.samples[i])
        p += float(posterior.probabilities[i])
        history.append({"probability": p, "items": int(np.sum(current >= 0))})
        i += 1
    items = np.flatnonzero(current >= 0)
    return Maxset(items, current[items], min(p, 1.0), i, p > p_min, history)


def alternatives(posterior: Posterior, problem) -> Iterator[tuple[Any, float]]:
    """``(answer, posterior)`` pairs, from the most to the least probable."""
    for sample, probability in zip(posterior.samples, posterior.probabilities):
        yield (sample if problem is None else problem.decode(sample)), float(probability)
