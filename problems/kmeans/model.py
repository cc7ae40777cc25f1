"""Balanced k-means as a binary program (thesis 7.2.3, eq. 7.2–7.6 and 7.14)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial.distance import pdist, squareform

from qvision.errors import ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.problem import Problem
from qvision.program import BinaryProgram
from qvision.program.builder import ProgramBuilder
from qvision.program.spaces import BalancedPartitions
from qvision.validate import whole_number

__all__ = ["BalancedKMeans", "Clustering", "validate_points", "validate_sizes"]


# Squared distances of coordinates beyond this overflow float64 (1e300 squared is inf).
MAX_COORDINATE = 1e100
# Largest generated task: its QUBO has points² × clusters couplings; beyond this no solver
# here takes it (the classical baseline stops at 8000 points).
MAX_GENERATED_POINTS = 100_000


def validate_points(points, field: str = "points") -> np.ndarray:
    """Points as a finite ``(n_points, n_features)`` float array, or a clear error."""
    try:
        if np.iscomplexobj(points):  # a cast would drop the imaginary parts with a warning only
            raise ValidationError(field, "holds complex numbers", "pass real coordinates (e.g. "
                                  "np.column_stack([z.real, z.imag]) for points in the plane)")
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as error:
        if isinstance(error, ValidationError):
            raise
        raise ValidationError(field, "is not a numeric array",
                              "pass an (n_points, n_features) array of numbers") from None
    if array.size == 0:
        raise ValidationError(field, f"is empty (shape {array.shape})",
                              "pass at least one point with at least one feature")
    if array.ndim != 2:
        raise ValidationError(field, f"has {array.ndim} dimension(s), expected 2",
                              "pass an (n_points, n_features) array; use x.reshape(-1, 1) "
                              "for one feature")
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise ValidationError(field, f"has shape {array.shape}",
                              "pass at least one point with at least one feature")
    bad = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
    if bad.size:
        raise ValidationError(field, f"has NaN or infinite values in rows {bad[:10].tolist()}",
                              "remove or impute those points")
    largest = float(np.abs(array).max())
    if largest > MAX_COORDINATE:
        raise ValidationError(field, f"has a value of {largest:.3g}, whose squared distances overflow",
                              "rescale the points (standardise each feature, for instance)")
    return array


def validate_sizes(sizes, num_points: int, field: str = "sizes") -> tuple[int, ...]:
    """Cluster sizes as positive integers summing to ``num_points``, or a clear error."""
    if np.isscalar(sizes):
        raise ValidationError(field, f"is the single number {sizes!r}",
                              "give one size per cluster, e.g. sizes=(4, 4, 4)")
    raw = np.asarray(sizes, dtype=np.float64).reshape(-1)
    if raw.size == 0:
        raise ValidationError(field, "names zero clusters", "give at least one cluster size")
    if not np.all(np.isfinite(raw)) or np.any(raw != np.round(raw)) or np.any(raw < 1):
        raise ValidationError(field, f"{list(sizes)} holds a value that is not a positive "
                              "integer", "every cluster needs a whole number of points, at least 1")
    out = tuple(int(s) for s in raw)
    if sum(out) != num_points:
        raise ValidationError(field, f"sum to {sum(out)} but there are {num_points} points",
                              "make the cluster sizes add up to the number of points")
    return out


@dataclass(frozen=True)
class Clustering:
    """A decoded clustering.

    Attributes
    ----------
    labels : (n_points,) int array
        Cluster of every point, ``0..K-1``; ``-1`` for a point that the sample assigns to no
        cluster or to several (only infeasible samples have those).
    num_clusters : int
    """

    labels: np.ndarray
    num_clusters: int

    @property
    def clusters(self) -> list[np.ndarray]:
        """Indices of the points in each cluster."""
        return [np.flatnonzero(self.labels == k) for k in range(self.num_clusters)]

    @property
    def sizes(self) -> tuple[int, ...]:
        return tuple(int(np.sum(self.labels == k)) for k in range(self.num_clusters))

    def to_dict(self) -> dict[str, Any]:
        return {"labels": self.labels.tolist(), "sizes": list(self.sizes)}


EXACT_BASELINE_POINTS = 500  # up to here the feasible point is balanced k-means' (< 0.1 s)
BOUND_BLOCK_ENTRIES = 1 << 19  # distances held at once by the multiplier bound (4 MiB)


def _same_cluster_couplings(pair_cost: np.ndarray, weights: np.ndarray, n: int) -> sp.csr_matrix:
    """The objective's couplings ``w_k d_ij`` between ``(k, i)`` and ``(k, j)``, ``i < j``, as
    a CSR matrix built in place: the condensed distances are already its rows in order, so
    nothing is sorted and no coordinate copy is made."""
    k = len(weights)
    lengths = np.arange(n - 1, -1, -1)  # row i holds the n - 1 - i points after it
    starts = np.concatenate([[0], np.cumsum(lengths)])
    pairs = int(starts[-1])
    index = np.int32 if n * k < 2**31 - 1 and k * pairs < 2**31 - 1 else np.int64
    after = (np.arange(pairs, dtype=index)
             - np.repeat((starts[:-1] - np.arange(1, n + 1)).astype(index), lengths))  # j of each pair
    indices = np.concatenate([after + index(c * n) for c in range(k)])
    indptr = np.concatenate([starts[:-1] + c * pairs for c in range(k)] + [[k * pairs]]).astype(index)
    data = (weights[:, None] * pair_cost[None, :]).ravel()
    return sp.csr_matrix((data, indices, indptr), shape=(n * k, n * k))


def _distance_rows(pair_cost: np.ndarray, n: int, first: int, last: int) -> np.ndarray:
    """Rows ``first:last`` of the squared-distance matrix, read from the condensed vector."""
    i = np.arange(first, last)[:, None]
    j = np.arange(n)[None, :]
    low, high = np.minimum(i, j), np.maximum(i, j)
    where = low * n - low * (low + 1) // 2 + (high - low - 1)  # condensed index of (low, high)
    return np.where(i == j, 0.0, pair_cost[np.where(i == j, 0, where)])


class BalancedKMeans(Problem):
    """Balanced k-means clustering: every cluster ``k`` holds exactly ``sizes[k]`` points.

    Variables are the one-hot entries ``Z[k, i]`` (point ``i`` in cluster ``k``), labelled
    ``(k, i)`` and ordered row-major (``vec(Z)``, index ``k·I + i``). The objective is
    eq. 7.14, ``Σ_k (1/s_k) Σ_i Σ_j Z_ki Z_kj ‖x_i − x_j‖²`` with ``i`` and ``j`` each over
    all points; it equals ``2 Σ_k Σ_{i∈k} ‖x_i − x̄_k‖²``, four times the Gaussian energy of
    eq. 7.11. The rows are ``point[i]: Σ_k Z_ki = 1`` and ``cluster[k]: Σ_i Z_ki = s_k``.

    Parameters
    ----------
    points : (n_points, n_features) array
    sizes : sequence of int
        Target size of each cluster; must sum to ``n_points``.
    """

    kind = "balanced-kmeans"

    def __init__(self, points, sizes):
        self.points = validate_points(points)
        self.sizes = validate_sizes(sizes, len(self.points))

    @property
    def num_points(self) -> int:
        return len(self.points)

    @property
    def num_clusters(self) -> int:
        return len(self.sizes)

    def distances(self) -> np.ndarray:
        """Squared Euclidean distances between all pairs of points."""
        return squareform(pdist(self.points, "sqeuclidean"))

    def compile(self) -> BinaryProgram:
        n, k = self.num_points, self.num_clusters
        pair_cost = pdist(self.points, "sqeuclidean")  # condensed: row i's pairs j > i, in order
        weights = 2.0 / np.asarray(self.sizes, dtype=np.float64)  # i<j and j>i both counted
        columns = np.arange(n * k)
        point_rows = sp.csr_matrix((np.ones(n * k), (columns % n, columns)), shape=(n, n * k))
        cluster_rows = sp.csr_matrix((np.ones(n * k), (columns // n, columns)), shape=(k, n * k))
        return (ProgramBuilder([(c, i) for c in range(k) for i in range(n)])
                .objective(_same_cluster_couplings(pair_cost, weights, n))
                .equal(point_rows, 1, names="point")
                .equal(cluster_rows, self.sizes, names="cluster")
                .enumerable(BalancedPartitions(self.sizes))
                .hints(feasible_point=self._baseline_sample(), multiplier_bound=self._bound(pair_cost))
                .build())

    def size_estimate(self) -> ProblemSize:
        """``n·k`` variables; same-cluster pairs and one-hot pairs as couplings; the balanced
        partitions exhaustive would visit. Nothing is built."""
        n, k = self.num_points, self.num_clusters
        return ProblemSize(n * k, k * n * (n - 1) // 2 + n * k * (k - 1) // 2,
                           BalancedPartitions(self.sizes).count(), items=n)

    def multiplier_bound(self) -> float:
        """``λ* = max_k max_j (1/s_k) · (sum of the s_k − 1 largest ‖x_j − x_l‖², l ≠ j)``.

        Every ``λ > λ*`` (the same for all rows) makes the feasible optimum the ground state.
        Proof sketch: the objective's couplings ``w = 2‖x_j − x_l‖²/s_k`` are non-negative.
        Every infeasible state has a feasible-ward move — dropping a surplus assignment;
        adding an unassigned point to an under-full cluster; moving a point from an
        over-full cluster (or a doubly assigned one) into an under-full or exactly-full
        cluster it also holds — that lowers the penalty by at least ``2λ``, removes
        assignments at no objective cost, and adds at most one point to a cluster that then
        holds at most ``s_k − 1`` others, raising the objective by at most ``2λ*``. So every
        infeasible state has a neighbour of strictly lower energy, and the lowest-energy
        state is feasible. Tested against brute force in ``tests/test_kmeans.py``.
        """
        return self._bound(pdist(self.points, "sqeuclidean"))

    def _bound(self, pair_cost: np.ndarray) -> float:
        """:meth:`multiplier_bound` from the condensed distances, a block of rows at a time
        (no ``n × n`` matrix: at 4000 points it would outweigh the program)."""
        n = self.num_points
        tops = sorted({size - 1 for size in self.sizes if size > 1})
        best = {top: 0.0 for top in tops}
        rows_per_block = max(1, BOUND_BLOCK_ENTRIES // max(n, 1))
        for first in range(0, n, rows_per_block):
            block = _distance_rows(pair_cost, n, first, min(first + rows_per_block, n))
            for top in tops:  # the `top` largest per row, summed largest first (as a full sort would)
                largest = np.sort(np.partition(block, n - top, axis=1)[:, n - top:], axis=1)[:, ::-1]
                best[top] = max(best[top], float(largest.sum(axis=1).max()))
        return max([best[size - 1] / size for size in set(self.sizes) if size > 1], default=0.0)

    def _baseline_sample(self) -> np.ndarray:
        """The feasible point: balanced k-means' labels up to :data:`EXACT_BASELINE_POINTS`
        points; past it a greedy balanced labelling (its assignment step is cubic in the
        points, seconds at 2000, while the program's couplings grow as their square)."""
        from .baseline import balanced_kmeans, greedy_balanced_labels

        if self.num_points <= EXACT_BASELINE_POINTS:
            return self.encode(balanced_kmeans(self.points, self.sizes, seed=0).labels)
        return self.encode(greedy_balanced_labels(self.points, self.sizes, seed=0))

    def encode(self, labels) -> np.ndarray:
        """The one-hot sample of a label vector (inverse of :meth:`decode`)."""
        labels = np.asarray(labels, dtype=np.int64).reshape(-1)
        if labels.shape != (self.num_points,) or labels.min() < 0 or labels.max() >= self.num_clusters:
            raise ValidationError("labels", f"must be {self.num_points} integers in "
                                  f"0..{self.num_clusters - 1}", "give one cluster per point")
        z = np.zeros((self.num_clusters, self.num_points), dtype=np.uint8)
        z[labels, np.arange(self.num_points)] = 1
        return z.reshape(-1)

    def feasible_chains(self, reads: int, rng):
        """Swap-move chains over balanced labellings (:class:`~.moves.SwapChains`)."""
        from .moves import SwapChains

        return SwapChains(self, reads, rng)

    def decode(self, sample) -> Clustering:
        z = np.asarray(sample).reshape(self.num_clusters, self.num_points)
        labels = np.argmax(z, axis=0).astype(np.int64)
        labels[z.sum(axis=0) != 1] = -1
        return Clustering(labels, self.num_clusters)

    # ---- probabilistic post-processing (thesis 7.3.3, Algorithm 1)
    def labels_of(self, samples) -> np.ndarray:
        """``(m, I)`` cluster labels of one-hot samples."""
        z = np.asarray(samples).reshape(-1, self.num_clusters, self.num_points)
        return np.argmax(z, axis=1)

    def canonical(self, samples) -> np.ndarray:
        """Labels renumbered, within each group of equal-size clusters, by first appearance."""
        labels = self.labels_of(samples)
        out = labels.copy()
        sizes = np.asarray(self.sizes)
        for size in np.unique(sizes):
            group = np.flatnonzero(sizes == size)
            if len(group) < 2:
                continue
            in_group = np.isin(labels, group)
            # First position of each group cluster in every row; order clusters by it.
            first = np.where(labels[:, None, :] == group[None, :, None], np.arange(self.num_points),
                             self.num_points).min(axis=2)
            rank = np.argsort(np.argsort(first, axis=1), axis=1)
            lookup = np.full((len(labels), self.num_clusters), -1)
            lookup[:, group] = group[rank]
            out = np.where(in_group, np.take_along_axis(lookup, labels, axis=1), out)
        return out

    def posterior_temperature(self, sigma: float) -> float:
        """Eq. 7.11 with covariance ``σ²I``: ``E = Σ_k Σ_{i∈k} ‖x_i − x̄_k‖² / (2σ²)``, and
        eq. 7.14's objective is ``2 Σ_k Σ_{i∈k} ‖x_i − x̄_k‖²``, so ``T = 4σ²``."""
        return 4.0 * float(sigma) ** 2

    def agreement_marginals(self, samples, probabilities) -> np.ndarray:
        """Per point, the posterior probability that it sits in its MAP cluster."""
        from .metrics import align_labels

        labels = self.labels_of(samples)
        aligned = np.stack([align_labels(l, labels[0], self.num_clusters) for l in labels])
        return probabilities @ (aligned == labels[0])

    def item_answer(self, sample) -> np.ndarray:
        return self.labels_of(sample)[0]

    def intersect_answers(self, current, sample) -> np.ndarray:
        """Align ``sample`` to ``current`` on the retained points, drop disagreeing points."""
        from .metrics import align_labels

        kept = np.flatnonzero(current >= 0)
        labels = self.labels_of(sample)[0]
        aligned = align_labels(labels[kept], current[kept], self.num_clusters)
        out = current.copy()
        out[kept[aligned != current[kept]]] = -1
        return out

    def objective_of(self, labels) -> float:
        """Eq. 7.14 evaluated directly from cluster means (``2 Σ_k Σ_{i∈k} ‖x_i − x̄_k‖²``)."""
        labels = np.asarray(labels)
        total = 0.0
        for c in range(self.num_clusters):
            members = self.points[labels == c]
            if len(members):
                total += 2.0 * float(((members - members.mean(axis=0)) ** 2).sum())
        return total

    @classmethod
    def generate(cls, *, points: int = 15, clusters: int = 3, dim: int = 2, d_min: float = 2.0,
                 d_max: float = 4.0, seed: int | None = None) -> "BalancedKMeans":
        """A synthetic task of thesis 7.4.2 with cluster sizes as equal as possible."""
        from .synthetic import generate_clusters

        whole_number(points, "points", f"generate 1 to {MAX_GENERATED_POINTS:,} points", low=1,
                     high=MAX_GENERATED_POINTS)
        whole_number(dim, "dim", "generate points of 1 to 1000 features", low=1, high=1000)
        whole_number(clusters, "clusters", "use at least one cluster", low=1)
        if clusters < 1 or points < clusters:
            raise ValidationError("points/clusters", f"{points} points cannot fill {clusters} "
                                  "clusters", "use at least one point per cluster")
        sizes = [points // clusters + (k < points % clusters) for k in range(clusters)]
        return generate_clusters(sizes, dim, d_min=d_min, d_max=d_max, seed=seed).problem()

    def to_dict(self) -> dict[str, Any]:
        return {"points": self.points.tolist(), "sizes": list(self.sizes)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "BalancedKMeans":
        missing = {"points", "sizes"} - set(data)
        if missing:
            raise ValidationError("data", f"lacks {sorted(missing)}",
                                  "a balanced-kmeans problem needs points and sizes")
        return cls(data["points"], data["sizes"])

    def __repr__(self) -> str:
        return (f"BalancedKMeans({self.num_points} points in {self.points.shape[1]} dimensions, "
                f"sizes={self.sizes})")
