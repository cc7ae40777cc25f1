"""Markov chains that stay feasible: the move sets of the constraint-preserving annealer.

A family whose constraints have a simple combinatorial form (one-hot rows with fixed
cluster sizes, per-frame partial injections) implements
a ``feasible_chains(reads, rng)`` method (feasible-anneal's protocol; a problem without
one has no move set), returning an object of this protocol. Each of its
``reads`` chains holds one feasible state; a move changes a handful of variables and
keeps every constraint satisfied, so the annealer never needs a penalty.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = ["FeasibleChains", "MAX_FLIPS"]

# Variables a move may change; moves that change fewer pad with direction 0.
MAX_FLIPS = 4


class FeasibleChains(Protocol):
    """``reads`` chains over the feasible states of one problem's program."""

    num_items: int
    """Moves per sweep (the problem's items: points, detections)."""

    def propose(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One random move per chain: ``(variables, directions)``, both ``(reads, MAX_FLIPS)``.

        ``directions`` is ``+1`` (the variable turns on), ``-1`` (off) or ``0`` (padding,
        or a move that changes nothing). The move is pending until :meth:`accept`.
        """

    def accept(self, mask: np.ndarray) -> None:
        """Apply the pending move of the chains where ``mask`` is true, drop the others."""

    def samples(self) -> np.ndarray:
        """The chains' current states as ``(reads, n)`` binary samples."""
