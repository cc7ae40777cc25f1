"""Synthetic clustering tasks of thesis 7.4.2."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvision.errors import ValidationError

from .model import BalancedKMeans, validate_sizes

__all__ = ["ClusteringTask", "generate_clusters"]


@dataclass(frozen=True)
class ClusteringTask:
    """A generated task with its ground truth."""

    points: np.ndarray
    labels: np.ndarray
    centres: np.ndarray
    sizes: tuple[int, ...]
    seed: int | None

    def problem(self) -> BalancedKMeans:
        """The balanced k-means problem of this task."""
        return BalancedKMeans(self.points, self.sizes)


def _centres(k: int, dim: int, d_min: float, d_max: float, rng, max_tries: int) -> np.ndarray:
    for _ in range(max_tries):
        centres = [np.zeros(dim)]
        for _ in range(k - 1):
            anchor = centres[rng.integers(len(centres))]
            direction = rng.normal(size=dim)
            direction /= np.linalg.norm(direction)
            candidate = anchor + direction * rng.uniform(d_min, d_max)
            gaps = np.linalg.norm(np.asarray(centres) - candidate, axis=1)
            if np.all((gaps >= d_min) & (gaps <= d_max)):
                centres.append(candidate)
            else:
                break
        if len(centres) == k:
            return np.asarray(centres)
    raise ValidationError("d_min/d_max", f"no {k} centres in {dim} dimensions with every "
                          f"pairwise distance in [{d_min}, {d_max}] were found in {max_tries} "
                          "tries", "widen the distance range or use more dimensions")


def generate_clusters(sizes=(5, 5, 5), dim: int = 2, *, d_min: float = 2.0, d_max: float = 4.0,
                      seed: int | None = None, max_tries: int = 10_000) -> ClusteringTask:
    """K unit-variance Gaussian clusters whose centres are pairwise ``d_min..d_max`` apart.

    The thesis fixes the construction but not the range; the defaults ``[2, 4]`` are ours.
    Points are returned in random order with their ground-truth cluster labels.

    Parameters
    ----------
    sizes : sequence of int
        Points per cluster.
    dim : int
        Dimension of the space.
    d_min, d_max : float
        Range of every pairwise distance between cluster centres.
    seed : int, optional
    """
    sizes = validate_sizes(sizes, int(np.sum(sizes)))
    if dim < 1:
        raise ValidationError("dim", f"is {dim}", "use at least one dimension")
    if not 0 <= d_min <= d_max:
        raise ValidationError("d_min/d_max", f"[{d_min}, {d_max}] is not a range",
                              "use 0 <= d_min <= d_max")
    rng = np.random.default_rng(seed)
    centres = _centres(len(sizes), dim, d_min, d_max, rng, max_tries)
    labels = np.repeat(np.arange(len(sizes)), sizes)
    points = centres[labels] + rng.normal(size=(len(labels), dim))
    order = rng.permutation(len(labels))
    return ClusteringTask(points[order], labels[order], centres, sizes, seed)
