"""Cutting a track where it hops from one person to another: its velocity jumps there.

Where two people cross and one of them is unseen (hidden behind the other, or missed by
the detector), the track of the hidden one can continue on the other: the boxes are close
for a frame or two, so every pair feature allows it. A person's velocity changes smoothly
(walkers turn and stop over many frames), so a track whose constant-velocity line over its
last few detections before a frame and over its first few after it differ by more than a
walker changes in that time has joined two people there. Cutting it leaves two fragments;
re-identification (:mod:`.reidentify`) then joins each to the fragment its motion continues.
"""

from __future__ import annotations

import numpy as np

from .kinematics import END_DETECTIONS, renumber_by_first_detection, window_lines
from .motion import to_cxcywh

__all__ = ["split_identity_hops", "velocity_jumps", "MAX_VELOCITY_CHANGE", "MIN_FIT"]

# Largest change of velocity (box heights per frame) between the lines through the detections
# before and after a frame that one person makes: walkers move 0.01-0.05 h per frame. (measured:
# docs/guide/defaults.md)
MAX_VELOCITY_CHANGE = 0.09
# Detections each line is fitted on at least.
MIN_FIT = 4


def velocity_jumps(labels, frames, boxes, *, window: int = END_DETECTIONS):
    """For every tracked detection: the change of velocity (box heights per frame, centre)
    between the line through up to ``window`` detections of its track before it and the
    line through up to ``window`` from it on, and whether both lines have :data:`MIN_FIT`
    detections. Returns ``(rows in (track, frame) order, change, known, residual)``, the
    last the squared residuals of the two lines in box heights (where a cut fits best)."""
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    rows = np.flatnonzero(labels >= 0)
    rows = rows[np.lexsort((frames[rows], labels[rows]))]
    if not len(rows):
        return rows, np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0)
    track = labels[rows]
    first = np.r_[0, np.flatnonzero(np.diff(track)) + 1]
    start = np.repeat(first, np.diff(np.r_[first, len(rows)]))        # first row of each row's track
    stop = np.repeat(np.r_[first[1:], len(rows)], np.diff(np.r_[first, len(rows)]))
    position = np.arange(len(rows))
    t = frames[rows].astype(float)
    t = t - t.mean()  # conditioning of the sums
    state = to_cxcywh(np.asarray(boxes, dtype=float)[rows])
    before = window_lines(t, state[:, :2], np.maximum(start, position - window), position)
    after = window_lines(t, state[:, :2], position, np.minimum(stop, position + window))
    height = np.maximum(state[:, 3], 1e-6)
    change = np.linalg.norm(after.slope - before.slope, axis=1) / height
    residual = (before.residual + after.residual) / height ** 2
    return rows, change, (before.count >= MIN_FIT) & (after.count >= MIN_FIT), residual


def split_identity_hops(labels, frames, boxes, *, max_change: float = MAX_VELOCITY_CHANGE) -> np.ndarray:
    """``labels`` with every track cut where its velocity jumps by more than
    ``max_change`` box heights per frame: once per run of such frames, where the lines
    through the detections before and after the cut fit them best.

    Examples
    --------
    A track that follows one walker leftwards and then another rightwards is cut where
    it turns; a walker who keeps going is left whole.

    >>> f = np.arange(30)
    >>> x = np.where(f < 15, 300 - 6 * f, 210 + 6 * (f - 15))
    >>> boxes = np.column_stack([x, np.full(30, 50.0), np.full(30, 40.0), np.full(30, 100.0)])
    >>> split_identity_hops(np.zeros(30, int), f, boxes).tolist() == [0] * 15 + [1] * 15
    True
    >>> boxes[:, 0] = 300 - 6 * f
    >>> set(split_identity_hops(np.zeros(30, int), f, boxes).tolist())
    {0}
    """
    labels = np.asarray(labels, dtype=np.int64)
    rows, change, known, residual = velocity_jumps(labels, frames, boxes)
    jump = known & (change > max_change)
    if not jump.any():
        return labels.copy()
    track = labels[rows]
    # one cut per run of jumping positions on a track: where two lines fit best
    run_start = jump & ~np.r_[False, jump[:-1] & (track[1:] == track[:-1])]
    run = np.cumsum(run_start) - 1
    candidates = np.flatnonzero(jump)
    best = np.full(run.max() + 1, -1)
    order = candidates[np.lexsort((residual[candidates], run[candidates]))]
    firsts = np.r_[True, run[order][1:] != run[order][:-1]]
    best[run[order][firsts]] = order[firsts]
    cut = np.zeros(len(rows), dtype=bool)
    cut[best[best >= 0]] = True
    new_track = np.r_[True, track[1:] != track[:-1]] | cut
    out = labels.copy()
    out[rows] = np.cumsum(new_track) - 1
    return renumber_by_first_detection(out)
