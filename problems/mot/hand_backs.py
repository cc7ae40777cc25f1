"""Handing a track's continuation back to the track it was taken from, across a gap.

Two people walking side by side, both missed for a few frames: one track ends, because its
person is unseen for longer than ``Δf_max``, while the other track, whose own person is
also unseen, links over a shorter gap to the first person's next box. The frame assignment
cannot tell (it sees a plausible box a box width away and no other claim on it), and
re-identification cannot either (the track is whole, and a box width is within its
tolerance). The motion can: the line through the ended track's last boxes leads to the
boxes after the gap, the taking track's own line before the gap does not. So every gap
inside a track where another track ended shortly before it is checked: where the ended
track's motion fits the boxes after the gap clearly better than the track's own motion
before it (:data:`TAKEOVER_MARGIN` times, and within the tolerance re-identification uses),
the boxes after the gap go back to the ended track, and the track that took them ends at
the gap, free to be re-identified with a later fragment. A track starting just after
another's gap, whose boxes continue the boxes before that gap, is the same case in reversed
time and is handled so.
"""

from __future__ import annotations

import numpy as np

from .kinematics import (
    BASE_TOLERANCE,
    CONTEXT,
    END_DETECTIONS,
    MAX_SIZE_CHANGE,
    MIN_SIZE,
    ONE_SIDED_MARGIN,
    TOLERANCE_PER_FRAME,
    motion_mismatch,
    side_motion,
)
from .motion import to_cxcywh

__all__ = ["return_taken_continuations", "TAKEOVER_MARGIN", "TAKEOVER_WITHIN"]

# How many times better the ended track's motion must fit the boxes after the gap than the track's
# own motion before it: one track's two sides against another's. (measured:
# docs/guide/defaults.md)
TAKEOVER_MARGIN = ONE_SIDED_MARGIN
# Frames before the boxes after a gap within which a track must have ended to claim them.
TAKEOVER_WITHIN = END_DETECTIONS


def _side(state, frames, rows, backward: bool):
    """The motion of ``rows`` (one side of a gap, in frame order) by the line through the
    boxes in the :data:`~.crossings.CONTEXT` frames next to the gap, as a crossing's side
    is read, or ``None`` with fewer than :data:`~.reidentify.MIN_SIZE` of them or no velocity."""
    if backward:
        rows = rows[frames[rows] < frames[rows[0]] + CONTEXT]
    else:
        rows = rows[frames[rows] > frames[rows[-1]] - CONTEXT]
    return side_motion(state, frames, rows, backward) if len(rows) >= MIN_SIZE else None


def _hand_back_forward(labels, frames, state, margin: float, within: int) -> np.ndarray:
    """One pass over the gaps inside tracks, in the order their boxes after the gap start."""
    labels = labels.copy()
    on = np.flatnonzero(labels >= 0)
    if not len(on):
        return labels
    order = on[np.lexsort((frames[on], labels[on]))]
    same = labels[order[1:]] == labels[order[:-1]]
    gap = np.flatnonzero(same & (frames[order[1:]] - frames[order[:-1]] >= 2))
    # each track's last row and its frame, kept up to date as boxes are handed back
    at_end = order[np.r_[~same, True]]
    last_row = np.zeros(labels[on].max() + 1, dtype=np.int64)
    end = np.full(len(last_row), np.iinfo(np.int64).min)
    last_row[labels[at_end]], end[labels[at_end]] = at_end, frames[at_end]
    # only gaps some other track ended shortly before can change; most have none
    ends = np.sort(frames[at_end])
    t2_all = frames[order[gap + 1]]
    some = np.searchsorted(ends, t2_all, side="left") - np.searchsorted(ends, t2_all - within, side="left") > 0
    gap = gap[some]
    gap = gap[np.argsort(frames[order[gap + 1]], kind="stable")]
    by_frame = np.argsort(frames, kind="stable")
    sorted_frames = frames[by_frame]
    for k in gap:
        before_row, after_row = order[k], order[k + 1]
        a = labels[before_row]
        if labels[after_row] != a:  # an earlier hand-back cut the track here
            continue
        t1, t2 = frames[before_row], frames[after_row]
        claim = np.flatnonzero((end >= t2 - within) & (end < t2))
        claim = claim[claim != a]
        # a track whose last box is more than a box height from the first box after the
        # gap is beyond any tolerance here (0.36 h plus a walk of at most 0.05 h a frame)
        claim = claim[np.linalg.norm(state[last_row[claim], :2] - state[after_row, :2], axis=1)
                      < state[after_row, 3]]
        if not len(claim):
            continue
        band = by_frame[np.searchsorted(sorted_frames, t1 - CONTEXT - within):
                        np.searchsorted(sorted_frames, t2 + CONTEXT, side="right")]
        mine = band[labels[band] == a]
        before = _side(state, frames, mine[frames[mine] <= t1], backward=False)
        after = _side(state, frames, mine[frames[mine] >= t2], backward=True)
        if before is None or after is None:
            continue
        kept = motion_mismatch(before, after, t2 - t1)
        best, owner = np.inf, -1
        for b in claim:
            theirs = band[labels[band] == b]
            other = _side(state, frames, theirs, backward=False)
            if other is None or abs(np.log(max(after[0][2], 1e-6) / max(other[0][2], 1e-6))) >= MAX_SIZE_CHANGE:
                continue
            swap = motion_mismatch(other, after, t2 - end[b])
            if swap < min(BASE_TOLERANCE + TOLERANCE_PER_FRAME * (t2 - end[b]), best):
                best, owner = swap, b
        if owner < 0 or margin * best >= kept:
            continue
        later = np.flatnonzero((labels == a) & (frames >= t2))
        labels[later] = owner
        end[owner], end[a] = end[a], t1
        last_row[owner], last_row[a] = last_row[a], before_row
    return labels


def return_taken_continuations(labels, frames, boxes, *, margin: float = TAKEOVER_MARGIN,
                               within: int = TAKEOVER_WITHIN) -> np.ndarray:
    """``labels`` with the boxes after a gap inside a track handed back to a track that
    ended at most ``within`` frames before them, where that track's motion fits them
    ``margin`` times better than the track's own motion before the gap; then the same in
    reversed time (a track starting just after a gap takes the boxes before it).

    Parameters
    ----------
    labels : (N,) int array
        Track of every detection, ``-1`` for none.
    frames : (N,) int array
    boxes : (N, 4) array of (left, top, width, height)
    margin : float
        How many times better the ended track must fit (:data:`TAKEOVER_MARGIN`).
    within : int
        Frames before the gap's far side the claiming track must have ended in
        (:data:`TAKEOVER_WITHIN`).

    Returns
    -------
    (N,) int array
        The same track ids, some boxes handed from one to another.

    Examples
    --------
    Two friends walk side by side, 40 px apart, and both are missed in frames 21-24. The
    left one's track ended at frame 20; the right one's took the left one's boxes from
    frame 25 on, and the right one starts a new track there. The left track gets its boxes
    back; the right one's two pieces are left for re-identification to join.

    >>> f = np.arange(40)
    >>> seen = (f <= 20) | (f >= 25)
    >>> x = np.r_[100.0 + f[seen], 140.0 + f[seen]]
    >>> frames = np.r_[f[seen], f[seen]]
    >>> boxes = np.column_stack([x, np.full(len(x), 50.0), np.full(len(x), 30.0), np.full(len(x), 90.0)])
    >>> truth = np.r_[np.zeros(seen.sum(), int), np.ones(seen.sum(), int)]
    >>> taken = truth.copy()
    >>> late = frames >= 25
    >>> taken[late & (truth == 0)] = 1       # the right one's track runs on along the left one
    >>> taken[late & (truth == 1)] = 2       # who starts a new track
    >>> fixed = return_taken_continuations(taken, frames, boxes)
    >>> bool((fixed[truth == 0] == 0).all()), bool((fixed[late & (truth == 1)] == 2).all())
    (True, True)
    """
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    state = to_cxcywh(np.asarray(boxes, dtype=float))
    labels = _hand_back_forward(labels, frames, state, margin, within)
    return _hand_back_forward(labels, -frames, state, margin, within)
