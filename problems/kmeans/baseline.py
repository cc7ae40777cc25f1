"""Classical balanced k-means (Malinen & Fränti, the thesis' reference [154]).

Lloyd iterations whose assignment step is a linear sum assignment of points onto cluster
slots: cluster ``k`` offers ``s_k`` slots, each costing the squared distance to its centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

__all__ = ["BalancedKMeansFit", "balanced_kmeans"]


@dataclass(frozen=True)
class BalancedKMeansFit:
    """Outcome of :func:`balanced_kmeans`."""

    labels: np.ndarray
    centres: np.ndarray
    iterations: int
    converged: bool


def balanced_kmeans(points: np.ndarray, sizes, *, max_iter: int = 1000, seed=None,
                    init: np.ndarray | None = None, tick=None) -> BalancedKMeansFit:
    """Cluster ``points`` into clusters of exactly ``sizes`` points.

    Parameters
    ----------
    points : (n, d) array
    sizes : sequence of int
        Size of each cluster, summing to ``n``.
    max_iter : int
        Upper bound on Lloyd iterations (the thesis runs up to 1000).
    seed : int or numpy Generator, optional
        Seeds the k-means++ initialisation.
    init : (K, d) array, optional
        Initial centres instead of k-means++.
    tick : callable, optional
        Called after every iteration (a progress bar's update).
    """
    points = np.asarray(points, dtype=np.float64)
    sizes = np.asarray(sizes, dtype=np.int64)
    rng = np.random.default_rng(seed)
    if init is None:
        # imported here: sklearn loads slowly
        from sklearn.cluster import kmeans_plusplus

        centres, _ = kmeans_plusplus(points, len(sizes),
                                     random_state=int(rng.integers(2**31 - 1)))
    else:
        centres = np.array(init, dtype=np.float64)
    slot_cluster = np.repeat(np.arange(len(sizes)), sizes)
    labels = np.full(len(points), -1)
    for iteration in range(1, max_iter + 1):
        cost = cdist(points, centres[slot_cluster], "sqeuclidean")
        _, slots = linear_sum_assignment(cost)
        new_labels = slot_cluster[slots]
        if np.array_equal(new_labels, labels):
            return BalancedKMeansFit(labels, centres, iteration, True)
        labels = new_labels
        centres = np.stack([points[labels == k].mean(axis=0) for k in range(len(sizes))])
        if tick is not None:
            tick()
    return BalancedKMeansFit(labels, centres, max_iter, False)


def greedy_balanced_labels(points: np.ndarray, sizes, *, seed=None) -> np.ndarray:
    """A balanced labelling in ``O(n k)`` per round and at most ``k`` rounds: k-means++
    centres, then every unassigned point proposes to its nearest centre that still has
    room and each centre keeps its nearest proposers up to its room (deferred acceptance).
    A feasible point where :func:`balanced_kmeans` (an ``O(n³)`` assignment per
    iteration) would cost more than the whole compile."""
    from sklearn.cluster import kmeans_plusplus

    points = np.asarray(points, dtype=np.float64)
    sizes = np.asarray(sizes, dtype=np.int64)
    rng = np.random.default_rng(seed)
    centres, _ = kmeans_plusplus(points, len(sizes), random_state=int(rng.integers(2**31 - 1)))
    cost = cdist(points, centres, "sqeuclidean")
    labels = np.full(len(points), -1)
    room = sizes.copy()
    while (labels < 0).any():
        waiting = np.flatnonzero(labels < 0)
        offer = np.where(room[None, :] > 0, cost[waiting], np.inf).argmin(axis=1)
        order = np.lexsort((cost[waiting, offer], offer))  # by centre, nearest first
        by_centre = offer[order]
        rank = np.arange(len(order)) - np.searchsorted(by_centre, by_centre)
        kept = order[rank < room[by_centre]]
        labels[waiting[kept]] = offer[kept]
        room -= np.bincount(offer[kept], minlength=len(sizes))
    return labels
