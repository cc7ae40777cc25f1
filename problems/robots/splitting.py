"""Cutting tracklets where a tracker may have swapped two robots (issue 29).

A tracker without appearance swaps identical robots where their boxes cross. Such a
tracklet carries two robots, and no assignment of whole tracklets can be right on both
sides. Its **candidate cut points** are the first box after each stretch of frames in
which it overlapped another tracklet's box (IoU of at least ``CUT_IOU``): where a swap can
happen, as a tracker does not swap robots that stay apart. :func:`split_game` cuts there;
the ceiling of the pieces (every piece on its true robot) is what an assignment that may
cut could reach at best.

Tried and not kept (issue 29's notes): the pieces as tracklets of one program with a
reward for consecutive pieces on one robot. On development games it took SCIP 183-623 s
against 1-3 s whole, and lowered MPIR (0.805 -> 0.787 on pure tracklets, 0.787 -> 0.782 on
tracker-made ones at reward 0.3).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from qvision.errors import ValidationError

from .game import Game, Tracklets
from .metrics import MPIRScorer, box_iou_pairs
from .synthetic import tracklet_truth

__all__ = ["CUT_IOU", "SplitGame", "candidate_cuts", "split_game", "ceilings"]

CUT_IOU = 0.1


@dataclass(frozen=True)
class SplitGame:
    """A game whose tracklets are the pieces of another's.

    Attributes
    ----------
    game : Game
        The same boxes, one tracklet per piece (box rows in the original order).
    parent : (P,) int
        The original tracklet of each piece.
    """

    game: Game
    parent: np.ndarray

    @property
    def cuts(self) -> int:
        return len(self.parent) - (int(self.parent.max()) + 1 if len(self.parent) else 0)


def candidate_cuts(game: Game, iou: float = CUT_IOU) -> np.ndarray:
    """Box rows where a piece starts: the first box of a tracklet after each stretch of
    its boxes that overlapped another tracklet's box of the same frame (IoU >= ``iou``)."""
    if not 0 < iou <= 1:
        raise ValidationError("iou", f"is {iou!r}", "use an overlap in (0, 1]")
    t = game.tracklets
    a, b, _ = box_iou_pairs(t.frame, t.box, t.frame, t.box, threshold=iou)
    close = np.zeros(len(t.frame), dtype=bool)
    close[a[t.tracklet[a] != t.tracklet[b]]] = True
    # rows run by tracklet, then frame: a stretch ends where close falls within one tracklet
    same = t.tracklet[1:] == t.tracklet[:-1]
    return np.flatnonzero(close[:-1] & ~close[1:] & same) + 1


def split_game(game: Game, cuts=None) -> SplitGame:
    """``game`` with its tracklets cut before the box rows ``cuts`` (default:
    :func:`candidate_cuts`)."""
    t = game.tracklets
    cuts = candidate_cuts(game) if cuts is None else np.asarray(cuts, dtype=np.int64)
    if len(cuts) and (cuts.min() < 0 or cuts.max() >= len(t.frame)):
        raise ValidationError("cuts", f"name rows outside 0..{len(t.frame) - 1}", "give box rows of the game")
    starts = np.zeros(len(t.frame), dtype=bool)
    starts[t.bounds()[:-1]] = True
    starts[cuts] = True
    piece = np.cumsum(starts) - 1
    parent = t.tracklet[starts]
    pieces = Tracklets(t.frame, piece, t.box, t.team_prob)
    return SplitGame(replace(game, tracklets=pieces), parent)


def ceilings(game: Game) -> tuple[float, float]:
    """MPIR with every tracklet on its true robot, and with every piece of
    :func:`split_game` on its own (what cutting at the candidate points could reach)."""
    pieces = split_game(game).game
    return (MPIRScorer(game).score_tracklets(tracklet_truth(game)),
            MPIRScorer(pieces).score_tracklets(tracklet_truth(pieces)))
