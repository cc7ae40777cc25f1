"""The motion tracker of ``qvision track`` (its warm start and baseline:
:func:`qvision.boxes.track_boxes`, a constant-velocity Kalman filter over all tracks at
once) on tracking data, and per-detection velocities for the pair features."""

from __future__ import annotations

import numpy as np

from qvision.boxes import BoxKalman, to_cxcywh, to_xywh, track_boxes

from .motchallenge import MOTData

__all__ = ["BoxKalman", "motion_tracker", "track_velocities", "to_xywh", "to_cxcywh"]


def motion_tracker(detections: MOTData, *, iou_threshold: float = 0.3, max_age: int = 10) -> np.ndarray:
    """Track ids of every detection by Kalman-predicted IoU (global order):
    :func:`qvision.boxes.track_boxes` on the detections. Unlike
    :func:`~.baseline.hungarian_tracker`, a person who walks on while unseen is still found
    where the motion says.
    """
    return track_boxes(detections.frames, detections.boxes, iou_threshold=iou_threshold, max_age=max_age)


def track_velocities(detections: MOTData, labels: np.ndarray) -> np.ndarray:
    """``(N, 4)`` velocity of ``(cx, cy, w, h)`` per frame at every detection.

    Estimated from the detection's neighbours on its track (``labels``, e.g. from
    :func:`motion_tracker`): the slope between the previous and the next detection, or the
    one neighbour at a track's end; zero for a detection alone on its track or a false
    positive (``-1``).
    """
    n = len(detections)
    velocity = np.zeros((n, 4))
    if not n:
        return velocity
    state = to_cxcywh(detections.boxes)
    order = np.lexsort((detections.frames, labels))
    lab, fr, st = labels[order], detections.frames[order].astype(float), state[order]
    has_prev = np.r_[False, (lab[1:] == lab[:-1]) & (lab[1:] >= 0)]
    has_next = np.r_[has_prev[1:], False]
    idx = np.arange(n)
    prev = np.where(has_prev, idx - 1, idx)
    nxt = np.where(has_next, np.minimum(idx + 1, n - 1), idx)
    span = fr[nxt] - fr[prev]
    slope = np.where(span[:, None] > 0, (st[nxt] - st[prev]) / np.maximum(span, 1)[:, None], 0.0)
    velocity[order] = slope
    return velocity
