"""Enumeration of balanced partitions, one per relabelling orbit, in vectorised chunks."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence

import numpy as np

__all__ = ["BalancedPartitions"]


def _combinations(n: int, k: int) -> np.ndarray:
    """All k-subsets of range(n) as rows of a (C(n, k), k) array, in lexicographic order."""
    if k == 0:
        return np.zeros((1, 0), dtype=np.int64)
    flat = np.fromiter(itertools.chain.from_iterable(itertools.combinations(range(n), k)),
                       dtype=np.int64, count=math.comb(n, k) * k)
    return flat.reshape(-1, k)


def _complement(combos: np.ndarray, n: int) -> np.ndarray:
    mask = np.ones((len(combos), n), dtype=bool)
    mask[np.arange(len(combos))[:, None], combos] = False
    return np.nonzero(mask)[1].reshape(len(combos), n - combos.shape[1])


class BalancedPartitions:
    """The feasible set of a balanced k-means program.

    Clusters of equal size are interchangeable (the objective weighs cluster ``k`` by
    ``1/s_k`` only), so the space lists each partition once: within a group of ``m``
    clusters of one size, the cluster with the lower index holds the lower smallest point.
    Each listed state stands for ``symmetry = Π m_g!`` labelled assignments.

    Parameters
    ----------
    sizes : sequence of int
        Target size of each cluster; they sum to the number of points.
    """

    def __init__(self, sizes: Sequence[int]):
        self.sizes = tuple(int(s) for s in sizes)
        self.num_points = sum(self.sizes)
        self.num_clusters = len(self.sizes)
        groups: dict[int, list[int]] = {}
        for k, s in enumerate(self.sizes):
            groups.setdefault(s, []).append(k)
        self.groups = list(groups.items())
        self.symmetry = math.prod(math.factorial(len(ks)) for _, ks in self.groups)

    def count(self) -> int:
        """Number of distinct balanced partitions, ``I! / (Π s_k! · Π m_g!)``."""
        labelled = math.factorial(self.num_points)
        for s in self.sizes:
            labelled //= math.factorial(s)
        return labelled // self.symmetry

    def labels(self, chunk_size: int = 1 << 16) -> Iterator[np.ndarray]:
        """Yield ``(m, I)`` int8 label matrices, every partition exactly once."""
        steps = []  # ("union", t) picks a group's points; ("block", k, s) fills cluster k
        for g, (size, ks) in enumerate(self.groups):
            last_group = g == len(self.groups) - 1
            steps.append(("union", 0 if last_group else size * len(ks)))
            steps.extend(("block", k, size) for k in ks)
        points = np.arange(self.num_points, dtype=np.int64)[None, :]
        start = np.full((1, self.num_points), -1, dtype=np.int8)
        yield from self._expand(start, points, np.zeros((1, 0), np.int64), steps, chunk_size)

    def chunks(self, chunk_size: int = 1 << 16) -> Iterator[np.ndarray]:
        """Yield ``(m, K·I)`` one-hot samples in row-major ``vec(Z)`` order (index k·I + i)."""
        clusters = np.arange(self.num_clusters, dtype=np.int8)[None, :, None]
        for labels in self.labels(chunk_size):
            yield (labels[:, None, :] == clusters).reshape(len(labels), -1).astype(np.uint8)

    def _expand(self, labels, outer, pool, steps, chunk_size):
        """Apply ``steps`` to a batch of partial partitions, splitting batches to bound memory.

        ``outer`` holds, per row, the sorted points not yet given to any group; ``pool`` the
        sorted points of the current group not yet given to a cluster.
        """
        if not steps:
            yield labels
            return
        step, rest = steps[0], steps[1:]
        if step[0] == "union":
            t = step[1] or outer.shape[1]
            combos = _combinations(outer.shape[1], t)
        else:
            size = step[2]
            # The smallest free point of the group anchors this cluster: one partition per orbit.
            tails = _combinations(pool.shape[1] - 1, size - 1) + 1
            combos = np.hstack([np.zeros((len(tails), 1), np.int64), tails])
        rows_per_batch = max(1, chunk_size // len(combos))
        for lo in range(0, len(labels), rows_per_batch):
            part = slice(lo, lo + rows_per_batch)
            for clo in range(0, len(combos), max(1, chunk_size)):
                chosen_pos = combos[clo:clo + chunk_size]
                yield from self._apply(step, rest, labels[part], outer[part], pool[part],
                                       chosen_pos, chunk_size)

    def _apply(self, step, rest, labels, outer, pool, chosen_pos, chunk_size):
        n_rows, n_combos = len(labels), len(chosen_pos)
        source = outer if step[0] == "union" else pool
        left_pos = _complement(chosen_pos, source.shape[1])
        chosen = source[:, chosen_pos].reshape(n_rows * n_combos, -1)
        left = source[:, left_pos].reshape(n_rows * n_combos, -1)
        labels = np.repeat(labels, n_combos, axis=0)
        if step[0] == "union":
            outer, pool = left, chosen
        else:
            labels[np.arange(len(labels))[:, None], chosen] = step[1]
            outer, pool = np.repeat(outer, n_combos, axis=0), left
        yield from self._expand(labels, outer, pool, rest, chunk_size)
