"""Exact inference on the lane HMM's chain: Viterbi, the N best paths (list Viterbi),
forward–backward marginals and the partition function; and ``viterbi`` as a solver.

Each step is a numpy operation over the ``K_t × K_{t+1}`` block of transition costs, so
a trajectory costs ``O(Σ K_t K_{t+1})``; the loop is over steps, not over states.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from qvision.lazy import lazy_module
from qvision.params import Int
from qvision.result import Result
from qvision.solver import Solver

if TYPE_CHECKING:
    from qvision.program import BinaryProgram

    from .model import LaneAssignment

special = lazy_module("scipy.special")

__all__ = ["viterbi", "best_paths", "forward_backward", "log_partition", "ViterbiSolver"]


def _blocks(problem: LaneAssignment, scale: float = 1.0):
    """Per step the unary costs and the transition-cost block to the next step."""
    o, k = problem.offsets, problem.counts
    pair_start = np.concatenate([[0], np.cumsum(k[:-1] * k[1:])])
    unary = [problem.unary[o[t]:o[t + 1]] / scale for t in range(problem.num_steps)]
    block = [problem.pair_cost[pair_start[t]:pair_start[t + 1]].reshape(k[t], k[t + 1]) / scale
             for t in range(problem.num_steps - 1)]
    return unary, block


def best_paths(problem: LaneAssignment, count: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest-cost paths (list Viterbi): choices ``(m, T)`` (local candidate
    indices) and costs ``(m,)``, best first; ``m < count`` when fewer paths exist."""
    unary, block = _blocks(problem)
    n = int(count)
    cost = np.full((len(unary[0]), n), np.inf)
    cost[:, 0] = unary[0]
    back_state, back_rank = [], []
    for t, trans in enumerate(block):
        k_now, k_next = trans.shape
        total = (cost[:, :, None] + trans[:, None, :]).reshape(k_now * n, k_next)
        keep = min(n, k_now * n)
        order = np.argsort(total, axis=0, kind="stable")[:keep]          # (keep, k_next)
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
    choice = np.zeros((len(ends), problem.num_steps), dtype=np.int64)
    state, rank = ends // n, ends % n
    for t in range(problem.num_steps - 1, -1, -1):
        choice[:, t] = state
        if t:
            state, rank = back_state[t - 1][state, rank], back_rank[t - 1][state, rank]
    return choice, flat[ends]


def viterbi(problem: LaneAssignment) -> tuple[np.ndarray, float]:
    """The most likely path (local candidate choices ``(T,)``) and its cost
    (:func:`best_paths` with one path, by argmin instead of sorting)."""
    unary, block = _blocks(problem)
    cost, back = unary[0], []
    for t, trans in enumerate(block):
        total = cost[:, None] + trans
        best = total.argmin(axis=0)
        back.append(best)
        cost = total[best, np.arange(len(best))] + unary[t + 1]
    choice = np.zeros(problem.num_steps, dtype=np.int64)
    choice[-1] = int(np.argmin(cost))
    for t in range(problem.num_steps - 2, -1, -1):
        choice[t] = back[t][choice[t + 1]]
    return choice, float(cost.min())


def _forward(unary, block):
    alpha = [-unary[0]]
    for t, trans in enumerate(block):
        alpha.append(special.logsumexp(alpha[-1][:, None] - trans, axis=0) - unary[t + 1])
    return alpha


def log_partition(problem: LaneAssignment, temperature: float = 1.0) -> float:
    """``log Σ_paths exp(−cost/T)`` by the forward algorithm."""
    return float(special.logsumexp(_forward(*_blocks(problem, temperature))[-1]))


def forward_backward(problem: LaneAssignment, temperature: float = 1.0) -> tuple[list, float]:
    """Per step the posterior of every candidate (a list of ``(K_t,)`` arrays) and
    ``log Z``, at temperature ``T`` (1: the HMM posterior)."""
    unary, block = _blocks(problem, temperature)
    alpha = _forward(unary, block)
    beta = [np.zeros(len(unary[-1]))]
    for t in range(len(block) - 1, -1, -1):
        beta.insert(0, special.logsumexp(-block[t] + (beta[0] - unary[t + 1])[None, :], axis=1))
    log_z = float(special.logsumexp(alpha[-1]))
    return [np.exp(a + b - log_z) for a, b in zip(alpha, beta)], log_z


class ForwardPartition:
    """The exact partition function of a lane problem, for ``boltzmann``."""

    def __init__(self, problem: LaneAssignment):
        self.problem = problem

    def log_partition(self, temperature: float, distinct: bool = False) -> float:
        return log_partition(self.problem, temperature)


class ViterbiSolver(Solver):
    """Exact MAP path of a :class:`LaneAssignment` by dynamic programming, linear in the
    trajectory's length; ``paths > 1`` returns the N best (list Viterbi)."""

    name = "viterbi"
    consumes = "problem"
    problem_types = ("lane-assignment",)  # by kind: listing solvers loads no networkx
    summary = "exact Viterbi decoding of a lane-assignment HMM (N best paths by list Viterbi)"
    exact_partition_function = True
    sample_count_parameter = "paths"
    parameters = {"paths": Int(1, low=1, doc="how many of the best paths to return, best first")}

    def run(self, problem: LaneAssignment, program: BinaryProgram, *, paths: int) -> Result:
        choice, cost = best_paths(problem, paths)
        result = Result.from_samples(program, problem.encode(choice),
                                     info={"status": "optimal", "path_costs": cost.tolist()})
        result.partition = ForwardPartition(problem)
        return result
