"""Exact inference on the lane HMM's chain (:class:`qvision.program.chain.Chain`): Viterbi, the
N best paths (list Viterbi), forward–backward marginals and the partition function. The
``viterbi`` solver (``qvision.plugins.viterbi``) decodes any chain-structured problem,
this family's among them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .model import LaneAssignment

__all__ = ["viterbi", "best_paths", "forward_backward", "log_partition"]


def best_paths(problem: LaneAssignment, count: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest-cost paths (list Viterbi): choices ``(m, T)`` (local candidate
    indices) and costs ``(m,)``, best first; ``m < count`` when fewer paths exist."""
    return problem.chain().best_paths(count)


def viterbi(problem: LaneAssignment) -> tuple[np.ndarray, float]:
    """The most likely path (local candidate choices ``(T,)``) and its cost."""
    return problem.chain().viterbi()


def log_partition(problem: LaneAssignment, temperature: float = 1.0) -> float:
    """``log Σ_paths exp(−cost/T)`` by the forward algorithm."""
    return problem.chain().log_partition(temperature)


def forward_backward(problem: LaneAssignment, temperature: float = 1.0) -> tuple[list, float]:
    """Per step the posterior of every candidate (a list of ``(K_t,)`` arrays) and
    ``log Z``, at temperature ``T`` (1: the HMM posterior)."""
    return problem.chain().marginals(temperature)
