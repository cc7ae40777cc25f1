"""Swap moves of balanced k-means: two points exchange clusters, so every point stays in
one cluster and every cluster keeps its size."""

from __future__ import annotations

import numpy as np


class SwapChains:
    """Chains of cluster labels ``(reads, I)``, started from random balanced labellings.

    Variable ``(c, i)`` is column ``c · I + i`` (the order of ``BalancedKMeans.encode``).
    A move picks two points; when their clusters differ it turns ``(a, i)`` and ``(b, j)``
    off and ``(b, i)`` and ``(a, j)`` on. Points of one cluster give an empty move.
    """

    def __init__(self, problem, reads: int, rng: np.random.Generator):
        self.problem = problem
        self.num_items = problem.num_points
        base = np.repeat(np.arange(problem.num_clusters), problem.sizes)
        self.labels = rng.permuted(np.tile(base, (reads, 1)), axis=1)
        self._pending = None

    def propose(self, rng):
        reads, points = self.labels.shape
        rows = np.arange(reads)
        i, j = rng.integers(points, size=(2, reads))
        a, b = self.labels[rows, i], self.labels[rows, j]
        variables = np.stack([a * points + i, b * points + i, b * points + j, a * points + j], 1)
        moved = (a != b)[:, None]
        directions = np.where(moved, np.array([-1, 1, -1, 1]), 0)
        self._pending = (i, j, a, b)
        return variables, directions

    def accept(self, mask):
        i, j, a, b = (x[mask] for x in self._pending)
        rows = np.flatnonzero(mask)
        self.labels[rows, i], self.labels[rows, j] = b, a

    def samples(self):
        reads, points = self.labels.shape
        z = np.zeros((reads, self.problem.num_clusters, points), dtype=np.uint8)
        z[np.arange(reads)[:, None], self.labels, np.arange(points)] = 1
        return z.reshape(reads, -1)
