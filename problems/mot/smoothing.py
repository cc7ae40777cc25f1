"""Smoothing each track's boxes over time: a detector's box noise is not where the person is.

A tracker that only labels the boxes it is given reports every box's noise as it came: with
boxes jittered by a tenth of their size, a share of them overlap the person by less than
the IoU 0.5 that scoring (and any user of the tracks) asks for. Kalman trackers report
their filtered state instead. Offline, both sides of each box are known, so each box is
replaced by the least-squares line (constant velocity of position and size) through the
track's boxes within ``half_window`` frames of it, evaluated at its frame: noise averages
out, and a walker's steady motion is followed without lag.
"""

from __future__ import annotations

import numpy as np

from qvision.validate import whole_number

from .kinematics import window_lines
from .motchallenge import MOTData

__all__ = ["smooth_tracks"]


def smooth_tracks(tracks: MOTData, half_window: int) -> MOTData:
    """``tracks`` with each box the line through its track's boxes within ``half_window``
    frames of it (left, top, width and height fitted apart) evaluated at its frame.

    ``half_window`` 0 returns the boxes as they are. Rows come back sorted by frame, then
    id; confidences are kept.

    Examples
    --------
    A walker's boxes with alternating noise: the line through them is the walk.

    >>> frames = np.arange(10)
    >>> noise = np.where(frames % 2, 3.0, -3.0)[:, None]
    >>> walk = np.column_stack([10.0 + 4 * frames, np.full(10, 50.0), np.full(10, 20.0), np.full(10, 60.0)])
    >>> tracks = MOTData(frames, np.ones(10, int), walk + noise, np.ones(10))
    >>> smoothed = smooth_tracks(tracks, 2)
    >>> bool(np.abs(smoothed.boxes - walk).max() < np.abs(noise).max() / 2)
    True
    """
    half_window = whole_number(half_window, "half_window",
                               "give a whole number of frames, 0 to keep the boxes as they are", low=0)
    order = np.lexsort((tracks.frames, tracks.ids))
    if half_window == 0 or not len(order):
        return tracks.subset(np.lexsort((tracks.ids, tracks.frames)))
    frames, ids = tracks.frames[order], tracks.ids[order]
    # (track, frame) as one sorted key, tracks spaced wider than a window reaches
    track = np.cumsum(np.r_[True, ids[1:] != ids[:-1]]) - 1
    key = track * (np.int64(np.ptp(frames)) + 2 * half_window + 2) + (frames - frames.min())
    lo = np.searchsorted(key, key - half_window, side="left")
    hi = np.searchsorted(key, key + half_window, side="right")
    t = (frames - frames.mean()).astype(float)
    boxes = window_lines(t, tracks.boxes[order].astype(float), lo, hi).at(t)
    smoothed = MOTData(frames, ids, boxes, tracks.conf[order])
    return smoothed.subset(np.lexsort((smoothed.ids, smoothed.frames)))
