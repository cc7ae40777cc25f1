"""Chain-structured choices: one candidate per step, a cost per candidate and per pair of
candidates at consecutive steps (an HMM's negative log-likelihood, a decoder's lattice).

A :class:`Chain` is data. It compiles to a :class:`~qvision.BinaryProgram` (one-hot rows
per step, the transition costs as couplings between consecutive steps, a row per
candidate that some predecessors may not precede) that every qvision solver takes, and it is decoded exactly by dynamic programming here: the best
path (Viterbi), the N best paths (list Viterbi), and forward–backward marginals with the
partition function. Each step is one numpy operation over the ``K_t × K_{t+1}`` block, so
a chain costs ``O(Σ K_t K_{t+1})``; the loop is over steps, not over states.

>>> chain = Chain.from_blocks([[0.0, 1.0], [1.0, 0.0], [0.0, 2.0]],
...                           [[[0.0, 3.0], [3.0, 0.0]], [[0.0, 3.0], [3.0, 0.0]]])
>>> choice, cost = chain.viterbi()
>>> choice.tolist(), cost
([0, 0, 0], 1.0)
>>> program = chain.program()
>>> float(program.objective(chain.encode(choice))[0])
1.0
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.binary_program import BinaryProgram
from qvision.program.builder import ProgramBuilder
from qvision.program.spaces import ChainPaths, OneHotProduct

sp = lazy_module("scipy.sparse")

__all__ = ["Chain", "consecutive_pairs", "viterbi_many"]


def _logsumexp(x: np.ndarray, axis: int) -> np.ndarray:
    """``log Σ exp(x)`` along ``axis`` (−inf where every term is): scipy's, without the
    per-call overhead that dominates on a chain's small blocks."""
    top = np.max(x, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        return np.log(np.exp(x - top).sum(axis=axis)) + np.squeeze(top, axis=axis)


def consecutive_pairs(counts) -> tuple[np.ndarray, np.ndarray]:
    """Every (candidate at ``t``, candidate at ``t + 1``) as global indices, each step's
    ``K_t × K_{t+1}`` block row-major: the order of :attr:`Chain.pair_cost`."""
    k = np.asarray(counts, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(k)])
    if len(k) > 1 and (k == k[0]).all():  # every step alike: one broadcast, no division
        grid = np.arange(k[0])
        first = offsets[:-2, None, None]
        shape = (len(k) - 1, k[0], k[0])
        return (np.broadcast_to(first + grid[None, :, None], shape).ravel(),
                np.broadcast_to(first + k[0] + grid[None, None, :], shape).ravel())
    k_now, k_next = k[:-1], k[1:]
    sizes = k_now * k_next
    step = np.repeat(np.arange(len(sizes)), sizes)
    within = np.arange(sizes.sum()) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    return offsets[step] + within // k_next[step], offsets[step + 1] + within % k_next[step]


@dataclass(frozen=True, eq=False)
class Chain:
    """Candidates per step and their costs.

    Attributes
    ----------
    offsets : (T + 1,) int array
        Step ``t`` holds the candidates ``offsets[t]:offsets[t + 1]`` (at least one each).
    unary : (N,) array
        The cost of each candidate.
    pair_cost : (Σ K_t K_{t+1},) array
        The transition costs, step after step, each ``K_t × K_{t+1}`` block row-major
        (``+inf`` forbids a transition).

    Examples
    --------
    Two steps of two candidates; switching costs 2:

    >>> chain = Chain.from_blocks([[0.0, 0.5], [1.0, 0.0]], [[[0.0, 2.0], [2.0, 0.0]]])
    >>> chain.best_paths(2)[1].tolist()  # stay on 0 (1.0), stay on 1 (0.5), ...
    [0.5, 1.0]
    >>> [m.round(3).tolist() for m in chain.marginals()[0]]
    [[0.441, 0.559], [0.349, 0.651]]
    """

    offsets: np.ndarray
    unary: np.ndarray
    pair_cost: np.ndarray

    def __post_init__(self):
        offsets = np.asarray(self.offsets, dtype=np.int64)
        counts = np.diff(offsets)
        if offsets.ndim != 1 or len(offsets) < 2 or offsets[0] != 0 or (counts < 1).any():
            raise ValidationError("offsets", "do not give every step at least one candidate",
                                  "give offsets 0 = o_0 < o_1 < ... < o_T")
        unary = np.asarray(self.unary, dtype=np.float64)
        pair_cost = np.asarray(self.pair_cost, dtype=np.float64)
        if unary.shape != (offsets[-1],) or not np.all(np.isfinite(unary)):
            raise ValidationError("unary", f"has shape {unary.shape} for {offsets[-1]} candidates, "
                                  "or a NaN or infinite cost", "give one finite cost per candidate")
        if pair_cost.shape != (int((counts[:-1] * counts[1:]).sum()),) or np.isnan(pair_cost).any() \
                or (pair_cost == -np.inf).any():
            raise ValidationError("pair_cost", f"has shape {pair_cost.shape}, or a NaN or -inf cost",
                                  "give every K_t x K_t+1 block of transition costs (inf forbids one)")
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "unary", unary)
        object.__setattr__(self, "pair_cost", pair_cost)

    @classmethod
    def from_blocks(cls, unary: Sequence, transitions: Sequence) -> "Chain":
        """A chain from per-step unary vectors and the ``T − 1`` transition matrices."""
        unary = [np.asarray(u, dtype=np.float64).reshape(-1) for u in unary]
        transitions = [np.asarray(m, dtype=np.float64) for m in transitions]
        if len(transitions) != max(len(unary) - 1, 0) or any(
                m.shape != (len(a), len(b)) for m, a, b in zip(transitions, unary, unary[1:])):
            raise ValidationError("transitions", "do not give one K_t x K_t+1 matrix between "
                                  "consecutive steps", "give T - 1 matrices shaped by the steps' candidates")
        offsets = np.concatenate([[0], np.cumsum([len(u) for u in unary])])
        pairs = np.concatenate([m.ravel() for m in transitions]) if transitions else np.zeros(0)
        return cls(offsets, np.concatenate(unary) if unary else np.zeros(0), pairs)

    # ------------------------------------------------------------------ shape
    @property
    def counts(self) -> np.ndarray:
        """Candidates per step, ``(T,)``."""
        return np.diff(self.offsets)

    @property
    def num_steps(self) -> int:
        return len(self.offsets) - 1

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)``: the global candidate indices of every transition, in ``pair_cost`` order."""
        return consecutive_pairs(self.counts)

    def blocks(self, scale: float = 1.0) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per step the unary costs and the transition block to the next step, over ``scale``."""
        o, k = self.offsets, self.counts
        start = np.concatenate([[0], np.cumsum(k[:-1] * k[1:])])
        unary = [self.unary[o[t]:o[t + 1]] / scale for t in range(self.num_steps)]
        block = [self.pair_cost[start[t]:start[t + 1]].reshape(k[t], k[t + 1]) / scale
                 for t in range(self.num_steps - 1)]
        return unary, block

    # ------------------------------------------------------------------ samples
    def encode(self, choice) -> np.ndarray:
        """0/1 samples from per-step candidate choices (local indices, ``(T,)`` or ``(m, T)``)."""
        single = np.ndim(choice) == 1
        choice = np.atleast_2d(np.asarray(choice, dtype=np.int64))
        if choice.shape[1] != self.num_steps or (choice < 0).any() or (choice >= self.counts).any():
            raise ValidationError("choice", f"has shape {choice.shape} or a choice outside a step's candidates",
                                  "give one candidate index in 0..counts[t]-1 per step")
        z = np.zeros((len(choice), self.offsets[-1]), dtype=np.uint8)
        z[np.arange(len(choice))[:, None], self.offsets[:-1] + choice] = 1
        return z[0] if single else z

    def decode(self, samples) -> np.ndarray:
        """Per-step local choices of samples ``(..., n)``: ``(..., T)``, ``-1`` where a step
        is not one-hot."""
        z = np.asarray(samples).astype(np.int64)
        on = np.add.reduceat(z, self.offsets[:-1], axis=-1)
        index = np.arange(z.shape[-1]) + 1
        first = np.maximum.reduceat(z * index, self.offsets[:-1], axis=-1) - 1 - self.offsets[:-1]
        return np.where(on == 1, first, -1)

    def cheapest(self) -> np.ndarray:
        """Per step, the candidate (local index) with the lowest unary cost (the first on a tie)."""
        starts = self.offsets[:-1]
        step = np.repeat(np.arange(self.num_steps), self.counts)
        best = np.minimum.reduceat(self.unary, starts)
        n = int(self.offsets[-1])
        first = np.where(self.unary == best[step], np.arange(n), n)
        return np.minimum.reduceat(first, starts) - starts

    def cost(self, choice) -> np.ndarray:
        """The cost of each path (``(m,)`` for ``(m, T)`` choices), evaluated on the chain."""
        choice = np.atleast_2d(np.asarray(choice, dtype=np.int64))
        k = self.counts
        total = self.unary[self.offsets[:-1] + choice].sum(axis=1)
        if self.num_steps > 1:
            start = np.concatenate([[0], np.cumsum(k[:-1] * k[1:])])[:-1]
            total = total + self.pair_cost[start + choice[:, :-1] * k[1:] + choice[:, 1:]].sum(axis=1)
        return total

    def program(self, labels: Sequence[Hashable] | None = None, *, feasible_choice=None,
                energy_resolution: float | None = None) -> BinaryProgram:
        """One-hot rows per step, unary costs as the linear term and transition costs as
        couplings between consecutive steps. A candidate that some predecessors may not
        precede gets one row ``z_b <= Σ_{a allowed} z_a``: exact under the one-hot rows,
        one row where pairwise exclusions would need one per forbidden pair, and a row
        MIQP solvers relax well; samplers get it as exclusions of ``b`` with the step's
        other candidates (:func:`qvision.program.slack.with_slack_variables` reads such rows so),
        not as slack bits. ``feasible_choice`` is the program's feasible point (default:
        the cheapest candidate of every step, or the best path where that one takes a
        forbidden transition)."""
        n = int(self.offsets[-1])
        a, b = self.pairs()
        allowed = np.isfinite(self.pair_cost)
        quadratic = sp.csr_matrix((self.pair_cost[allowed], (a[allowed], b[allowed])), shape=(n, n))
        step = np.repeat(np.arange(self.num_steps), self.counts)
        rows = sp.csr_matrix((np.ones(n), (step, np.arange(n))), shape=(self.num_steps, n))
        space = OneHotProduct(self.offsets) if allowed.all() else ChainPaths(self.offsets, allowed)
        builder = (ProgramBuilder(range(n) if labels is None else labels)
                   .objective(quadratic, self.unary).equal(rows, 1, names="step").enumerable(space))
        has_forbidden = np.zeros(n, dtype=bool)  # candidates with a forbidden predecessor
        has_forbidden[b[~allowed]] = True
        blocked = np.flatnonzero(has_forbidden)
        if len(blocked):
            row_of = np.full(n, -1)
            row_of[blocked] = np.arange(len(blocked))
            keep = allowed & (row_of[b] >= 0)
            matrix = sp.csr_matrix((np.concatenate([np.ones(len(blocked)), -np.ones(keep.sum())]),
                                    (np.concatenate([np.arange(len(blocked)), row_of[b[keep]]]),
                                     np.concatenate([blocked, a[keep]]))), shape=(len(blocked), n))
            steps = step[blocked]
            local = (blocked - self.offsets[steps]).tolist()
            builder.at_most(matrix, 0, names=[f"enter[{t},{c}]" for t, c in zip(steps.tolist(), local)])
        if feasible_choice is None:
            feasible_choice = self.cheapest()
            if not np.isfinite(self.cost(feasible_choice)[0]):
                feasible_choice = self.viterbi()[0]
        return builder.hints(feasible_point=self.encode(feasible_choice),
                             energy_resolution=energy_resolution).build()

    # ------------------------------------------------------------------ exact inference
    def best_paths(self, count: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The ``count`` lowest-cost paths (list Viterbi): choices ``(m, T)`` and costs
        ``(m,)``, best first; ``m < count`` when fewer allowed paths exist."""
        unary, block = self.blocks()
        n = int(count)
        cost = np.full((len(unary[0]), n), np.inf)
        cost[:, 0] = unary[0]
        back_state, back_rank = [], []
        for t, trans in enumerate(block):
            k_now, k_next = trans.shape
            total = (cost[:, :, None] + trans[:, None, :]).reshape(k_now * n, k_next)
            keep = min(n, k_now * n)
            order = np.argsort(total, axis=0, kind="stable")[:keep]
            best = np.take_along_axis(total, order, axis=0)
            cost = np.full((k_next, n), np.inf)
            cost[:, :keep] = best.T + unary[t + 1][:, None]
            state = np.zeros((k_next, n), dtype=np.int64)
            rank = np.zeros((k_next, n), dtype=np.int64)
            state[:, :keep], rank[:, :keep] = (order // n).T, (order % n).T
            back_state.append(state)
            back_rank.append(rank)
        flat = cost.ravel()
        finite = np.flatnonzero(np.isfinite(flat))
        ends = finite[np.argsort(flat[finite], kind="stable")][:n]
        choice = np.zeros((len(ends), self.num_steps), dtype=np.int64)
        state, rank = ends // n, ends % n
        for t in range(self.num_steps - 1, -1, -1):
            choice[:, t] = state
            if t:
                state, rank = back_state[t - 1][state, rank], back_rank[t - 1][state, rank]
        return choice, flat[ends]

    def viterbi(self) -> tuple[np.ndarray, float]:
        """The lowest-cost path (local choices ``(T,)``) and its cost."""
        unary, transitions = self.padded()
        steps = self.num_steps
        reach = np.empty_like(unary)  # the best cost of reaching every candidate
        reach[0] = unary[0]
        minimum, add = np.minimum.reduce, np.add
        # the costs added in list Viterbi's order, so ties break alike; the views made up front
        for before, block, cost, after in zip(reach[:-1, :, None], transitions, unary[1:], reach[1:]):
            add(minimum(before + block, axis=0), cost, out=after)
        if not np.isfinite(reach[-1]).any():
            raise ValidationError("pair_cost", "forbids every path", "allow at least one transition chain")
        pointers = (reach[:-1, :, None] + transitions).argmin(axis=1).tolist()
        path = [int(reach[-1].argmin())]
        for t in range(steps - 2, -1, -1):
            path.append(pointers[t][path[-1]])
        return np.array(path[::-1], dtype=np.int64), float(reach[-1, path[0]])

    def padded(self, width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The chain as dense arrays: unary ``(T, K)`` and transitions ``(T − 1, K, K)``,
        ``K = width`` (default: the most candidates of a step); a candidate a step does not
        have costs ``+inf``, so it is never chosen."""
        k = self.counts
        width = int(k.max()) if width is None else int(width)
        steps = self.num_steps
        step = np.repeat(np.arange(steps), k)
        unary = np.full((steps, width), np.inf)
        unary[step, np.arange(self.offsets[-1]) - self.offsets[step]] = self.unary
        transitions = np.full((max(steps - 1, 0), width, width), np.inf)
        if steps > 1:
            a, b = self.pairs()
            at = step[a]
            transitions[at, a - self.offsets[at], b - self.offsets[at + 1]] = self.pair_cost
        return unary, transitions

    def _forward(self, unary, block) -> list[np.ndarray]:
        alpha = [-unary[0]]
        for t, trans in enumerate(block):
            alpha.append(_logsumexp(alpha[-1][:, None] - trans, axis=0) - unary[t + 1])
        return alpha

    def log_partition(self, temperature: float = 1.0) -> float:
        """``log Σ_paths exp(−cost / T)`` by the forward algorithm."""
        return float(_logsumexp(self._forward(*self.blocks(temperature))[-1], axis=0))

    def marginals(self, temperature: float = 1.0) -> tuple[list[np.ndarray], float]:
        """Forward–backward: per step the posterior of every candidate (``(K_t,)`` arrays)
        and ``log Z``, at temperature ``T`` (1: an HMM's posterior)."""
        unary, block = self.blocks(temperature)
        alpha = self._forward(unary, block)
        beta = [np.zeros(len(unary[-1]))]
        for t in range(len(block) - 1, -1, -1):
            beta.insert(0, _logsumexp(-block[t] + (beta[0] - unary[t + 1])[None, :], axis=1))
        log_z = float(_logsumexp(alpha[-1], axis=0))
        return [np.exp(a + b - log_z) for a, b in zip(alpha, beta)], log_z


VITERBI_BATCH_CELLS = 1 << 18  # transition entries per batch of viterbi_many: 2 MiB stays in cache


def viterbi_many(chains: Sequence[Chain]) -> tuple[np.ndarray, np.ndarray]:
    """The lowest-cost path of every chain, in one max-product pass per step over all of them.

    Chains of different lengths and widths are padded (candidates a step lacks cost
    ``+inf``; steps after a chain's end hold one free candidate), so each step is one numpy
    operation over the batch: a few thousand short chains decode at a cost per chain
    far below a Python loop over each one's steps. Ties go to the lowest candidate index,
    as :meth:`Chain.viterbi` does; paths and costs are the same.

    Parameters
    ----------
    chains : sequence of Chain

    Returns
    -------
    choices : (B, T_max) int array
        Local candidate indices per step, ``-1`` past a chain's end.
    costs : (B,) array
        Each path's cost.

    Raises
    ------
    ValidationError
        When some chain forbids every path (named by its position).

    Examples
    --------
    >>> first = Chain.from_blocks([[0.0, 1.0], [1.0, 0.0]], [[[0.0, 3.0], [3.0, 0.0]]])
    >>> second = Chain.from_blocks([[2.0, 0.0]], [])
    >>> choices, costs = viterbi_many([first, second])
    >>> choices.tolist(), costs.tolist()
    ([[0, 0], [1, -1]], [1.0, 0.0])
    """
    chains = list(chains)
    if not chains:
        return np.zeros((0, 0), dtype=np.int64), np.zeros(0)
    lengths = np.array([chain.num_steps for chain in chains])
    width = max(int(chain.counts.max()) for chain in chains)
    per_chain = max(int(lengths.max()) * width * width, 1)
    batch = max(1, VITERBI_BATCH_CELLS // per_chain)
    parts = [_viterbi_batch(chains[i:i + batch], width) for i in range(0, len(chains), batch)]
    choices = np.vstack([np.pad(c, ((0, 0), (0, int(lengths.max()) - c.shape[1])), constant_values=-1)
                         for c, _ in parts])
    costs = np.concatenate([cost for _, cost in parts])
    blocked = np.flatnonzero(~np.isfinite(costs))
    if len(blocked):
        raise ValidationError("pair_cost", f"of chain {blocked[0]} forbids every path",
                              "allow at least one transition chain")
    return choices, costs


def _viterbi_batch(chains: list[Chain], width: int) -> tuple[np.ndarray, np.ndarray]:
    lengths = np.array([chain.num_steps for chain in chains])
    steps, count = int(lengths.max()), len(chains)
    unary = np.full((steps, count, width), np.inf)
    transitions = np.full((max(steps - 1, 0), count, width, width), np.inf)
    for i, chain in enumerate(chains):
        u, m = chain.padded(width)
        unary[:len(u), i], transitions[:len(m), i] = u, m
        if len(u) < steps:  # past its end: one free candidate, reached free from anywhere
            unary[len(u):, i, 0] = 0.0
            transitions[len(u) - 1:, i, :, 0] = 0.0
    reach = np.empty((steps, count, width))  # the best cost of reaching every candidate
    reach[0] = unary[0]
    minimum, add = np.minimum.reduce, np.add
    # the costs added in list Viterbi's order, so ties break alike; the views made up front
    for before, block, cost, after in zip(reach[:-1, :, :, None], transitions, unary[1:], reach[1:]):
        add(minimum(before + block, axis=1), cost, out=after)
    # every step's best predecessors in one operation, then the path read back through them
    back = (reach[:-1, :, :, None] + transitions).argmin(axis=2)
    rows = np.arange(count)
    choice = np.zeros((count, steps), dtype=np.int64)
    choice[:, -1] = reach[-1].argmin(axis=1)
    for t in range(steps - 2, -1, -1):
        choice[:, t] = back[t, rows, choice[:, t + 1]]
    return np.where(np.arange(steps)[None, :] < lengths[:, None], choice, -1), reach[-1, rows, choice[:, -1]]
