"""Cutting tracklets where a tracker may have swapped two robots (issue 29).

A tracker without appearance swaps identical robots where their boxes cross. Such a
tracklet carries two robots, and no assignment of whole tracklets can be right on both
sides. Its **candidate cut points** are the first box after each stretch of frames in
which it overlapped another tracklet's box (IoU of at least ``CUT_IOU``): where a swap can
happen, as a tracker does not swap robots that stay apart. :func:`split_game` cuts there;
the ceiling of the pieces (every piece on its true robot) is what an assignment that may
cut could reach at best.

:func:`split_costs` makes the cuts variables of eq. 5.1: the pieces are the program's
tracklets, each piece's unary cost is weighted by its share of its tracklet's boxes, and
consecutive pieces are linked by a cut cost paid only where they go to two robots. Put on
one robot, the pieces of a tracklet cost exactly what the whole tracklet costs, so every
answer of the uncut program is an answer of the cut one at the same energy: cutting can
only lower the optimum, and does so where a piece fits another robot by more than the cut
cost.

A tracklet whose jersey turns from one team's to the other's carries two robots for
certain (a robot does not change team), so :func:`jersey_cuts` finds those points and
``identify`` cuts there before the program is built (``jersey_cuts=True``, its default):
each side is then a tracklet of its own, weighed in full. As pieces of one tracklet they
weigh by their share of it, and on development games no cut program used such a point at
any cut cost that did not lose elsewhere.

Tried and not kept (issue 29's notes): the pieces as plain tracklets of one program with a
reward for consecutive pieces on one robot. On development games it took SCIP 183-623 s
against 1-3 s whole, and lowered MPIR (0.805 -> 0.787 on pure tracklets, 0.787 -> 0.782 on
tracker-made ones at reward 0.3): every piece paid its own offset and duration cost.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from qvision.errors import ValidationError

from .features import (
    CostSettings,
    CostTerms,
    build_costs,
    field_trajectories,
    overlapping_pairs,
)
from .game import Game, Tracklets
from .metrics import MPIRScorer, box_iou_pairs
from .synthetic import tracklet_truth

__all__ = ["CUT_IOU", "MIN_PIECE", "JERSEY_CHANGE", "SplitGame", "candidate_cuts", "jersey_cuts", "split_game",
           "cut_at_jersey_changes", "split_costs", "ceilings"]

# The overlap that makes a candidate cut (measured: docs/guide/defaults.md).
CUT_IOU = 0.2
# Boxes every piece keeps at least (one second at 30 fps): a piece of a few boxes carries no
# evidence of its own, and a candidate every few frames, where two boxes flicker in and out of
# overlap. (measured: docs/guide/defaults.md)
MIN_PIECE = 30
# How far a tracklet's mean jersey probability must move, between its boxes before a point and
# after it, for jersey_cuts to cut there (the two sides must also favour different teams).
# (measured: docs/guide/defaults.md)
JERSEY_CHANGE = 0.25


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
        """Candidate cut points: pieces less tracklets."""
        return len(self.parent) - (int(self.parent.max()) + 1 if len(self.parent) else 0)

    def used_cuts(self, robot) -> np.ndarray:
        """Pieces an answer (a robot per piece) cuts before: each that follows a piece of the
        same tracklet on another robot, or where one of the two is unassigned."""
        robot = np.asarray(robot)
        same = self.parent[1:] == self.parent[:-1]
        return np.flatnonzero(same & (robot[1:] != robot[:-1])) + 1

    def cuts_used(self, robot) -> int:
        """How many cut points an answer cuts at (:meth:`used_cuts`)."""
        return len(self.used_cuts(robot))


def _check_min_piece(min_piece) -> None:
    if not isinstance(min_piece, (int, np.integer)) or isinstance(min_piece, bool) or min_piece < 1:
        raise ValidationError("min_piece", f"is {min_piece!r}", "use a whole number of boxes >= 1")


def candidate_cuts(game: Game, iou: float | None = None, min_piece: int | None = None) -> np.ndarray:
    """Box rows where a piece starts: the first box of a tracklet after each stretch of
    its boxes that overlapped another tracklet's box of the same frame (IoU >= ``iou``),
    where that leaves at least ``min_piece`` boxes to every piece (the earlier of two
    close points is kept). Defaults: :data:`CUT_IOU`, :data:`MIN_PIECE`."""
    iou = CUT_IOU if iou is None else iou
    min_piece = MIN_PIECE if min_piece is None else min_piece
    if not 0 < iou <= 1:
        raise ValidationError("iou", f"is {iou!r}", "use an overlap in (0, 1]")
    _check_min_piece(min_piece)
    t = game.tracklets
    a, b, _ = box_iou_pairs(t.frame, t.box, t.frame, t.box, threshold=iou)
    close = np.zeros(len(t.frame), dtype=bool)
    close[a[t.tracklet[a] != t.tracklet[b]]] = True
    # rows run by tracklet, then frame: a stretch ends where close falls within one tracklet
    same = t.tracklet[1:] == t.tracklet[:-1]
    points = np.flatnonzero(close[:-1] & ~close[1:] & same) + 1
    if min_piece == 1 or not len(points):
        return points
    bounds = t.bounds()
    first, end = bounds[t.tracklet[points]], bounds[t.tracklet[points] + 1]
    kept, last = [], -1
    for row, start, stop in zip(points.tolist(), first.tolist(), end.tolist()):
        begin = last if last >= start else start  # the first row of the piece this point ends
        if row - begin >= min_piece and stop - row >= min_piece:
            kept.append(row)
            last = row
    return np.array(kept, dtype=np.int64)


def jersey_cuts(game: Game, change: float | None = None, min_piece: int | None = None) -> np.ndarray:
    """Box rows where a tracklet's jersey turns to the other team.

    Each tracklet is cut where its mean share of the first team (``p_home / (p_home +
    p_away)``) differs most between the boxes before and after, scaled by the sides'
    sizes; each side is then searched again (binary segmentation). A cut is kept where
    the two means differ by at least ``change``, fall on either side of one half, and
    leave at least ``min_piece`` boxes to each side. Defaults: :data:`JERSEY_CHANGE`,
    :data:`MIN_PIECE`.

    >>> from dataclasses import replace
    >>> from qvision.problems.robots import GameSettings, Tracklets, generate_game
    >>> game = generate_game(0, GameSettings(frames=60))
    >>> t = game.tracklets
    >>> rows = np.flatnonzero(t.tracklet == 0)  # the first tracklet turns team at its 41st box
    >>> jersey = t.team_prob.copy()
    >>> jersey[rows[:40]], jersey[rows[40:]] = [0.9, 0.1], [0.1, 0.9]
    >>> flipped = replace(game, tracklets=Tracklets(t.frame, t.tracklet, t.box, jersey))
    >>> jersey_cuts(flipped, min_piece=10).tolist() == [rows[40]], len(jersey_cuts(game, min_piece=10))
    (True, 0)
    """
    change = JERSEY_CHANGE if change is None else change
    min_piece = MIN_PIECE if min_piece is None else min_piece
    if not 0 < change <= 1:
        raise ValidationError("change", f"is {change!r}", "use a difference of probabilities in (0, 1]")
    _check_min_piece(min_piece)
    t = game.tracklets
    # the first team's share of the two probabilities: a classifier's scores need not sum to 1
    both = t.team_prob.sum(axis=1)
    first = np.divide(t.team_prob[:, 0], both, out=np.full(len(both), 0.5), where=both > 0)
    total = np.r_[0.0, np.cumsum(first)]  # total[i]: the rows before i
    bounds = t.bounds()
    lo, hi = bounds[:-1], bounds[1:]
    points = []
    while len(lo):
        # every segment's split positions at once: lo + m .. hi - m
        count = np.maximum(hi - lo - 2 * min_piece + 1, 0)
        segment = np.repeat(np.arange(len(lo)), count)
        if not len(segment):
            break
        at = lo[segment] + min_piece + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        a, b = lo[segment], hi[segment]
        left = (total[at] - total[a]) / (at - a)
        right = (total[b] - total[at]) / (b - at)
        score = np.abs(left - right) * np.sqrt((at - a) * (b - at) / (b - a))
        order = np.lexsort((-score, segment))  # each segment's best position first
        first = order[np.r_[True, segment[order][1:] != segment[order][:-1]]]
        cut = first[(np.abs(left[first] - right[first]) >= change)
                    & ((left[first] - 0.5) * (right[first] - 0.5) < 0)]
        points.append(at[cut])
        lo, hi = np.r_[a[cut], at[cut]], np.r_[at[cut], b[cut]]
    return np.sort(np.concatenate(points)) if points else np.zeros(0, dtype=np.int64)


def cut_at_jersey_changes(game: Game, change: float | None = None) -> SplitGame:
    """``game`` cut at its :func:`jersey_cuts`: what ``identify`` solves by default."""
    return split_game(game, jersey_cuts(game, change))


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


def split_costs(game: Game, settings: CostSettings | None = None, *, cuts=None, trajectories=None,
                whole: CostTerms | None = None) -> tuple[SplitGame, CostTerms]:
    """The pieces of :func:`split_game` and their cost terms, for a program that may cut.

    Every piece's terms are read off its tracklet's smoothed trajectory (not one smoothed
    over the piece alone); self-localisation and jersey terms are the piece's own means,
    the duration and fallen terms its tracklet's (evidence about the whole tracklet), and
    ``share`` weighs each piece's unary cost by its part of the tracklet's boxes. Of the
    continuation pairs (eq. 5.8) between pieces, a pair from a piece that is not its
    tracklet's last is kept only where its partner shares a frame with the next piece (and
    symmetrically at the partner's side): where putting both on one robot means a cut, so
    pieces kept together have exactly their tracklets' pairs. ``links`` joins consecutive pieces.
    ``trajectories`` and ``whole`` (the uncut game's :func:`~.features.field_trajectories`
    and :func:`~.features.build_costs` with the same settings) are computed when not given.
    """
    split = split_game(game, cuts)
    trajectories = trajectories or field_trajectories(game, settings)
    whole = whole or build_costs(game, settings, trajectories=trajectories)
    costs = build_costs(split.game, settings, trajectories=trajectories)
    parent = split.parent
    lengths = np.diff(split.game.tracklets.bounds())
    share = lengths / np.bincount(parent, weights=lengths)[parent]
    following = np.r_[parent[1:] == parent[:-1], False]  # piece p + 1 continues piece p
    preceding = np.r_[False, following[:-1]]
    links = np.column_stack([np.flatnonzero(following), np.flatnonzero(following) + 1])

    # a pair that is not its tracklets' own is kept where it means a cut: its partner
    # shares a frame with the piece after (or before) it
    M = len(parent)
    shared = overlapping_pairs(costs.frames, int(split.game.tracklets.frame.max()) + 1)
    shared = np.r_[shared[:, 0] * M + shared[:, 1], shared[:, 1] * M + shared[:, 0]]
    j, k = costs.pair_j, costs.pair_k
    keep = ((parent[j] != parent[k])
            & (~following[j] | np.isin((j + 1) * M + k, shared))
            & (~preceding[k] | np.isin(j * M + k - 1, shared)))
    unary = dict(costs.unary)
    for name in ("duration", "fallen"):
        unary[name] = whole.unary[name][:, parent]
    return split, CostTerms(unary, j[keep], k[keep], {n: c[keep] for n, c in costs.pairwise.items()},
                            costs.blocked, costs.frames, costs.teams, share=share, links=links)


def ceilings(game: Game, jersey: bool = True) -> tuple[float, float]:
    """MPIR with every tracklet on its true robot, and with every piece on its own: the
    pieces of :func:`split_game` after cutting at the :func:`jersey_cuts` (``jersey``),
    what ``identify(split=True)`` could reach at best."""
    pieces = split_game(cut_at_jersey_changes(game).game if jersey else game).game
    return (MPIRScorer(game).score_tracklets(tracklet_truth(game)),
            MPIRScorer(pieces).score_tracklets(tracklet_truth(pieces)))
