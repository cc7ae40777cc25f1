"""Undoing identity swaps where two people cross: the motion on either side decides.

While two people overlap, their boxes look alike to every pair feature, and the frame
assignment (which links detections at most ``Δf_max`` frames apart) cannot see that one
walks left and the other right. The swap it then makes is plain once the crossing is
over: each track's motion before the crossing leads to the *other* track after it. Here
every stretch where two tracks' boxes overlap is such a crossing; a constant-velocity line
fitted to each track's detections in the frames just before and just after it
(:mod:`.reidentify`'s fit, through every box there)
says which continuation each track's motion leads to, in both directions, and the two
tracks exchange their continuations where the exchanged pairing fits clearly better and
within the tolerance re-identification uses. Detections inside the crossing go to the
identity whose line (interpolated from before to after) passes nearer.

Where one of the two tracks starts or ends inside a short crossing (someone stepping out
from behind another, or disappearing behind them), the other track's two sides decide
alone, with a wider margin (:data:`ONE_SIDED_MARGIN`).
"""

from __future__ import annotations

import numpy as np

from .features import overlapping_track_pairs
from .kinematics import (
    BASE_TOLERANCE,
    CONTEXT,
    END_DETECTIONS,
    ONE_SIDED_MARGIN,
    TOLERANCE_PER_FRAME,
    motion_mismatch,
    side_motion,
)
from .motion import to_cxcywh

__all__ = ["repair_crossings", "crossing_episodes", "CROSSING_IOU", "SWAP_MARGIN", "ONE_SIDED_FRAMES"]

# Boxes of two tracks overlapping by more than this in a frame are crossing there.
CROSSING_IOU = 0.3
# The exchanged pairing must fit this many times better than the kept one: people walking side by
# side fit both pairings alike, and stay as the problem labelled them. (measured:
# docs/guide/defaults.md)
SWAP_MARGIN = 1.5
# Where the other track is born or ends inside a crossing (someone stepping out from behind
# another), one track's two sides decide alone: over crossings of at most ONE_SIDED_FRAMES.
# (measured: docs/guide/defaults.md)
ONE_SIDED_FRAMES = CONTEXT


def crossing_episodes(labels, frames, boxes, *, min_iou: float = CROSSING_IOU):
    """``(first track, second track, first frame, last frame)`` of every stretch where two
    tracks' boxes overlap by more than ``min_iou`` (frames of one stretch at most
    ``END_DETECTIONS`` apart), as an ``(E, 4)`` int array."""
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    a, b = overlapping_track_pairs(labels, frames, boxes, min_iou)
    if not len(a):
        return np.zeros((0, 4), dtype=np.int64)
    first, second = np.minimum(labels[a], labels[b]), np.maximum(labels[a], labels[b])
    at = frames[a]
    order = np.lexsort((at, second, first))
    first, second, at = first[order], second[order], at[order]
    new = np.r_[True, (first[1:] != first[:-1]) | (second[1:] != second[:-1])
                | (at[1:] - at[:-1] > END_DETECTIONS)]
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], len(at)] - 1
    return np.column_stack([first[starts], second[starts], at[starts], at[ends]])






def repair_crossings(labels, frames, boxes, *, min_iou: float = CROSSING_IOU,
                     margin: float = SWAP_MARGIN) -> np.ndarray:
    """``labels`` with the continuations of two crossing tracks exchanged where their
    motion says the problem swapped them.

    Parameters
    ----------
    labels : (N,) int array
        Track of every detection, ``-1`` for none.
    frames : (N,) int array
    boxes : (N, 4) array of (left, top, width, height)
    min_iou : float
        Overlap at which two tracks are crossing (:data:`CROSSING_IOU`).
    margin : float
        How many times better the exchanged pairing must fit (:data:`SWAP_MARGIN`).

    Returns
    -------
    (N,) int array
        The same track ids, exchanged after each repaired crossing.

    Examples
    --------
    Two walkers cross at frame 10 and the labels swap there; the repair swaps them back.

    >>> frames = np.repeat(np.arange(21), 2)
    >>> x = np.column_stack([100 + 5 * np.arange(21), 200 - 5 * np.arange(21)]).ravel()
    >>> boxes = np.column_stack([x, np.full(42, 50.0), np.full(42, 30.0), np.full(42, 90.0)])
    >>> truth = np.tile([0, 1], 21)
    >>> swapped = np.where(frames > 10, 1 - truth, truth)
    >>> bool((repair_crossings(swapped, frames, boxes) == truth).all())
    True
    """
    labels = np.asarray(labels, dtype=np.int64).copy()
    frames = np.asarray(frames, dtype=np.int64)
    boxes = np.asarray(boxes, dtype=float)
    state = to_cxcywh(boxes)
    episodes = crossing_episodes(labels, frames, boxes, min_iou=min_iou)
    episodes = episodes[np.argsort(episodes[:, 2], kind="stable")]
    by_frame = np.argsort(frames, kind="stable")
    sorted_frames = frames[by_frame]
    for k, (first, second, lo, hi) in enumerate(episodes):
        # the two tracks' detections near the crossing (in frame order): a look-up in the
        # band of frames around it, not over the sequence
        band = by_frame[np.searchsorted(sorted_frames, lo - CONTEXT):
                        np.searchsorted(sorted_frames, hi + CONTEXT, side="right")]
        rows = [band[labels[band] == t] for t in (first, second)]
        before = [side_motion(state, frames, r[(frames[r] < lo) & (frames[r] >= lo - CONTEXT)], False) for r in rows]
        after = [side_motion(state, frames, r[(frames[r] > hi) & (frames[r] <= hi + CONTEXT)], True) for r in rows]
        end = [frames[r][frames[r] < lo].max() if side else None for r, side in zip(rows, before)]
        start = [frames[r][frames[r] > hi].min() if side else None for r, side in zip(rows, after)]
        # a track born inside the crossing (someone stepping out from behind another) or
        # ending there has one side only: the other track's two sides still say which
        # continuation its motion leads to, over a short crossing (one line does not carry
        # across a long one: friends side by side overlap for their whole walk)
        two_sided = all(before + after)
        if not two_sided and hi - lo > ONE_SIDED_FRAMES:
            continue
        kept = [motion_mismatch(before[i], after[i], start[i] - end[i]) for i in (0, 1) if before[i] and after[i]]
        pairs = [i for i in (0, 1) if before[i] and after[1 - i]]
        swap = [motion_mismatch(before[i], after[1 - i], start[1 - i] - end[i]) for i in pairs]
        allowed = [BASE_TOLERANCE + TOLERANCE_PER_FRAME * (start[1 - i] - end[i]) for i in pairs]
        needed = margin if two_sided else max(margin, ONE_SIDED_MARGIN)
        if not (kept and swap and all(e < a for e, a in zip(swap, allowed)) and needed * sum(swap) < sum(kept)):
            continue
        later = [np.flatnonzero((labels == t) & (frames > hi)) for t in (first, second)]
        labels[later[0]], labels[later[1]] = second, first
        # later crossings of these people now carry the exchanged ids
        rest = episodes[k + 1:]
        rest[:, :2] = np.where(rest[:, 2:3] > hi, np.select([rest[:, :2] == first, rest[:, :2] == second],
                                                            [second, first], rest[:, :2]), rest[:, :2])
        _assign_inside(labels, frames, state, rows, (first, second), before, after, end, start, lo, hi)
    return labels


def _line(tail, end, head, start, t):
    """Centres ``(len(t), 2)`` along one identity through a crossing: from its end before
    (``tail``, at frame ``end``) to its start after (``head``, at ``start``), or on from the
    one side it has."""
    if tail is None:
        return head[0][None, :2] + head[1][None, :2] * (start - t)[:, None]  # per backward frame
    if head is None:
        return tail[0][None, :2] + tail[1][None, :2] * (t - end)[:, None]
    share = np.clip((t - end) / max(start - end, 1), 0, 1)[:, None]
    return tail[0][None, :2] * (1 - share) + head[0][None, :2] * share


def _assign_inside(labels, frames, state, rows, ids, before, after, end, start, lo, hi) -> None:
    """Give the two tracks' detections in frames ``[lo, hi]`` to the identity whose line,
    from its end before the crossing to its exchanged start after it, passes nearer (both
    boxes of a frame by a 2×2 assignment)."""
    inside = np.concatenate([r[(frames[r] >= lo) & (frames[r] <= hi)] for r in rows])
    if not len(inside):
        return
    t = frames[inside].astype(float)
    # identity i: before[i] joined to after[1 - i]
    predicted = [_line(before[i], end[i], after[1 - i], start[1 - i], t) for i in (0, 1)]
    distance = np.column_stack([np.linalg.norm(state[inside, :2] - predicted[i], axis=1) for i in (0, 1)])
    choice = (distance[:, 1] < distance[:, 0]).astype(int)
    for frame in np.unique(t):  # two boxes in one frame go to different identities
        both = np.flatnonzero(t == frame)
        if len(both) == 2:
            d = distance[both]
            straight = d[0, 0] + d[1, 1] <= d[0, 1] + d[1, 0]
            choice[both] = [0, 1] if straight else [1, 0]
    labels[inside] = np.asarray(ids)[choice]
