"""Feasible spaces: enumerable feasible sets that a compiled program carries as data.

The exhaustive solver visits a program's :class:`FeasibleSpace` instead of all ``2**n``
states. The spaces here are generic (products of one-hot groups, per-block partial
injections, balanced partitions) and hold only arrays and integers, so a compiled program
pickles and solves without the family that compiled it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from typing import Protocol

import numpy as np

__all__ = ["FeasibleSpace", "product_chunks", "OneHotProduct", "ChainPaths", "PartialInjections",
           "injection_options", "injection_count", "BalancedPartitions"]


class FeasibleSpace(Protocol):
    """An enumerable description of a program's feasible set, supplied by a problem.

    The exhaustive solver uses it to visit only feasible assignments instead of all
    ``2**n`` states. Where the problem has a symmetry (for example relabelling clusters of
    equal size), the space may list one representative per orbit; ``symmetry`` is then the
    number of feasible assignments each representative stands for.
    """

    symmetry: int

    def count(self) -> int:
        """Number of states that :meth:`chunks` yields."""

    def chunks(self, chunk_size: int) -> Iterator[np.ndarray]:
        """Yield ``(m, n)`` binary matrices of feasible states, ``m <= chunk_size``."""


def product_chunks(sizes: Sequence[int], chunk_size: int) -> Iterator[tuple[np.ndarray, ...]]:
    """Every combination of one option per group (``sizes[g]`` options in group ``g``), in
    lexicographic order, as per-group index arrays of at most ``chunk_size`` combinations.

    >>> [picks for picks in product_chunks([2, 3], 4)][1]
    (array([1, 1]), array([1, 2]))
    """
    total = math.prod(int(size) for size in sizes)
    for lo in range(0, total, chunk_size):
        yield np.unravel_index(np.arange(lo, min(lo + chunk_size, total), dtype=np.int64), sizes)


class OneHotProduct:
    """Exactly one variable on in each group of consecutive columns.

    Parameters
    ----------
    offsets : (g + 1,) int array
        Group ``t`` holds the columns ``offsets[t]`` to ``offsets[t + 1] − 1``; every group
        has at least one.

    Examples
    --------
    >>> space = OneHotProduct([0, 2, 5])
    >>> space.count(), next(space.chunks(2)).tolist()
    (6, [[1, 0, 1, 0, 0], [1, 0, 0, 1, 0]])
    """

    symmetry = 1

    def __init__(self, offsets):
        self.offsets = np.asarray(offsets, dtype=np.int64).reshape(-1)
        self.sizes = np.diff(self.offsets)

    def count(self) -> int:
        return math.prod(int(k) for k in self.sizes)

    def chunks(self, chunk_size: int = 1 << 16) -> Iterator[np.ndarray]:
        n = int(self.offsets[-1])
        for picks in product_chunks(self.sizes.tolist(), chunk_size):
            z = np.zeros((len(picks[0]), n), dtype=np.uint8)
            z[np.arange(len(z))[:, None], self.offsets[:-1] + np.column_stack(picks)] = 1
            yield z


class ChainPaths:
    """One variable on in each group of consecutive columns, where the choices of
    consecutive groups must form an allowed pair (the paths of a chain that forbids some
    transitions).

    Parameters
    ----------
    offsets : (g + 1,) int array
        As :class:`OneHotProduct`'s.
    allowed : (Σ K_t K_{t+1},) bool array
        Whether each transition may be taken, each ``K_t × K_{t+1}`` block row-major.

    Examples
    --------
    >>> space = ChainPaths([0, 2, 4], [True, False, True, True])  # 0 -> 1 is forbidden
    >>> space.count(), next(space.chunks(8)).tolist()
    (3, [[1, 0, 1, 0], [0, 1, 1, 0], [0, 1, 0, 1]])
    """

    symmetry = 1

    def __init__(self, offsets, allowed):
        self.offsets = np.asarray(offsets, dtype=np.int64).reshape(-1)
        self.sizes = np.diff(self.offsets)
        allowed = np.asarray(allowed, dtype=bool).reshape(-1)
        starts = np.concatenate([[0], np.cumsum(self.sizes[:-1] * self.sizes[1:])])
        self.blocks = [allowed[starts[t]:starts[t + 1]].reshape(self.sizes[t], self.sizes[t + 1])
                       for t in range(len(self.sizes) - 1)]

    def count(self) -> int:
        ways = np.ones(int(self.sizes[0]), dtype=object)  # Python ints: path counts outgrow any float
        for block in self.blocks:
            ways = ways @ block.astype(object)
        return int(ways.sum())

    def chunks(self, chunk_size: int = 1 << 16) -> Iterator[np.ndarray]:
        n, steps = int(self.offsets[-1]), len(self.sizes)
        pending = [np.arange(self.sizes[0], dtype=np.int64)[:, None]]  # prefixes, depth first
        while pending:
            prefix = pending.pop()
            t = prefix.shape[1]
            if t == steps:
                z = np.zeros((len(prefix), n), dtype=np.uint8)
                z[np.arange(len(prefix))[:, None], self.offsets[:-1] + prefix] = 1
                yield z
                continue
            rows, following = np.nonzero(self.blocks[t - 1][prefix[:, -1]])
            grown = np.column_stack([prefix[rows], following])
            pending += [grown[i:i + chunk_size] for i in range(0, len(grown), chunk_size)][::-1]


def injection_options(num_items: int, num_labels: int) -> np.ndarray:
    """Every labelling of one block: rows of ``num_items`` labels in ``0..L`` (``L`` means
    none), no real label ``0..L−1`` used twice. Count: ``Σ_k C(D, k) · L!/(L−k)!``.

    >>> injection_options(2, 1).tolist()
    [[0, 1], [1, 0], [1, 1]]
    """
    rows = []
    for labels in itertools.product(range(num_labels + 1), repeat=num_items):
        real = [t for t in labels if t < num_labels]
        if len(real) == len(set(real)):
            rows.append(labels)
    return np.array(rows, dtype=np.int64).reshape(len(rows), num_items)


def injection_count(num_items: int, num_labels: int) -> int:
    """How many rows :func:`injection_options` has, by formula (nothing is built).

    >>> injection_count(3, 4)
    73
    """
    return sum(math.comb(num_items, k) * math.perm(num_labels, k)
               for k in range(min(num_items, num_labels) + 1))


class PartialInjections:
    """Per block (a frame), its items (detections) take distinct real labels (tracks) or none.

    A labelling turns on ``item_columns[i, label]`` for every item (``−1``: no variable, as
    for "none" when a missed detection has no variable of its own) and, per block and real
    label that no item of the block holds, ``vacant_columns[block, label]`` (the dummy
    detection a track without a detection holds). Blocks cross: the space is their product,
    in lexicographic order of the blocks' labellings (:func:`injection_options`).

    Parameters
    ----------
    items_per_block : sequence of int
        Items of each block; items are numbered block after block.
    num_labels : int
        Real labels ``L``; label ``L`` means none.
    item_columns : (N, L + 1) int array
    vacant_columns : (blocks, L) int array, optional

    Examples
    --------
    >>> space = PartialInjections([1], 2, [[0, 1, -1]])
    >>> space.count(), next(space.chunks(8)).tolist()
    (3, [[1, 0], [0, 1], [0, 0]])
    """

    symmetry = 1

    def __init__(self, items_per_block: Sequence[int], num_labels: int, item_columns,
                 vacant_columns=None):
        self.detections_per_frame = [int(d) for d in items_per_block]
        self.num_tracks = int(num_labels)
        self.item_columns = np.asarray(item_columns, dtype=np.int64).reshape(-1, self.num_tracks + 1)
        self.vacant_columns = (None if vacant_columns is None else
                               np.asarray(vacant_columns, dtype=np.int64).reshape(-1, self.num_tracks))
        self.num_variables = int(max(self.item_columns.max(initial=-1),
                                     -1 if self.vacant_columns is None else self.vacant_columns.max(initial=-1))) + 1
        self.block_of = np.repeat(np.arange(len(self.detections_per_frame)), self.detections_per_frame)

    def count(self) -> int:
        """The number of labellings, by formula (nothing is enumerated)."""
        return self.count_for(self.detections_per_frame, self.num_tracks)

    @staticmethod
    def count_for(items_per_block: Sequence[int], num_labels: int) -> int:
        """:meth:`count` of a space of this shape, before any columns exist.

        >>> PartialInjections.count_for([3, 3, 3], 4) == 73 ** 3
        True
        """
        return math.prod(injection_count(int(d), int(num_labels)) for d in items_per_block)

    @property
    def options(self) -> list[np.ndarray]:
        """Every block's labellings, built on first use, once per distinct item count."""
        if not hasattr(self, "_options"):
            table = {d: injection_options(d, self.num_tracks) for d in set(self.detections_per_frame)}
            self._options = [table[d] for d in self.detections_per_frame]
        return self._options

    def chunks(self, chunk_size: int = 1 << 16) -> Iterator[np.ndarray]:
        for picks in product_chunks([len(o) for o in self.options], chunk_size):
            yield self.states(np.hstack([opt[p] for opt, p in zip(self.options, picks)]))

    def states(self, labels: np.ndarray) -> np.ndarray:
        """The ``(m, n)`` binary states of ``(m, N)`` labellings (each a valid one)."""
        m, T = len(labels), self.num_tracks
        z = np.zeros((m, self.num_variables), dtype=np.uint8)
        columns = self.item_columns[np.arange(labels.shape[1]), labels]
        rows, items = np.nonzero(columns >= 0)
        z[rows, columns[rows, items]] = 1
        if self.vacant_columns is not None:
            held = np.zeros((m, len(self.detections_per_frame), T + 1), dtype=bool)
            held[np.arange(m)[:, None], self.block_of[None, :], labels] = True
            rows, blocks, tracks = np.nonzero(~held[:, :, :T])
            z[rows, self.vacant_columns[blocks, tracks]] = 1
        return z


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
    """Partitions of ``I`` items into clusters of given sizes, one-hot in ``vec(Z)`` order
    (column ``k·I + i``): the feasible set of a balanced k-means program.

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
