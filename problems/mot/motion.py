"""Constant-velocity motion of boxes: a Kalman filter over all tracks at once, the motion
tracker built on it (warm start and baseline of ``qvision track``), and per-detection
velocities for the pair features.

Boxes move as ``(cx, cy, w, h)`` with constant velocity; process and measurement noise are
proportional to the box height (the usual setting of SORT-style trackers), so the filter
behaves alike for near and far people.
"""

from __future__ import annotations

import numpy as np
from .assignment import min_cost_assignment

from .features import box_iou
from .motchallenge import MOTData

__all__ = ["BoxKalman", "motion_tracker", "track_velocities", "to_xywh", "to_cxcywh"]

POSITION_NOISE = 1 / 20   # standard deviation per frame, as a share of the box height
VELOCITY_NOISE = 1 / 160


def to_cxcywh(boxes: np.ndarray) -> np.ndarray:
    return np.hstack([boxes[:, :2] + boxes[:, 2:] / 2, boxes[:, 2:]])


def to_xywh(state: np.ndarray) -> np.ndarray:
    """``(left, top, w, h)`` of ``(cx, cy, w, h, ...)`` rows; sizes a motion shrank below
    zero become 1e-3, so the box stays a box."""
    size = np.maximum(state[:, 2:4], 1e-3)
    return np.hstack([state[:, :2] - size / 2, size])


class BoxKalman:
    """Kalman filters of ``k`` tracks, stacked: ``mean (k, 8)``, ``cov (k, 8, 8)``."""

    def __init__(self) -> None:
        self.mean = np.zeros((0, 8))
        self.cov = np.zeros((0, 8, 8))

    def add(self, boxes: np.ndarray) -> None:
        """Start one track per ``(left, top, w, h)`` box, at rest."""
        z = to_cxcywh(boxes)
        h = z[:, 3:4]
        std = np.hstack([np.repeat(2 * POSITION_NOISE * h, 4, 1), np.repeat(10 * VELOCITY_NOISE * h, 4, 1)])
        self.mean = np.vstack([self.mean, np.hstack([z, np.zeros_like(z)])])
        self.cov = np.concatenate([self.cov, np.einsum("ki,ij->kij", std ** 2, np.eye(8))])

    def predict(self, rows: np.ndarray | None = None) -> None:
        """One frame forward for ``rows`` (default: every track)."""
        rows = np.arange(len(self.mean)) if rows is None else rows
        m, c = self.mean[rows], self.cov[rows]  # copies (fancy indexing)
        h = np.maximum(m[:, 3:4], 1e-6)
        m[:, :4] += m[:, 4:]
        # F P F^T with F = [[I, I], [0, I]], written out on the blocks
        c[:, :4, :] += c[:, 4:, :]
        c[:, :, :4] += c[:, :, 4:]
        q = np.hstack([np.repeat(POSITION_NOISE * h, 4, 1), np.repeat(VELOCITY_NOISE * h, 4, 1)]) ** 2
        c[:, np.arange(8), np.arange(8)] += q
        self.mean[rows], self.cov[rows] = m, c

    def update(self, rows: np.ndarray, boxes: np.ndarray) -> None:
        """Correct tracks ``rows`` with their measured ``(left, top, w, h)`` boxes."""
        if not len(rows):
            return
        z = to_cxcywh(boxes)
        m, c = self.mean[rows], self.cov[rows]
        r = (POSITION_NOISE * z[:, 3:4]) ** 2 * np.ones((1, 4))
        s = c[:, :4, :4] + np.einsum("ki,ij->kij", r, np.eye(4))
        gain = np.linalg.solve(s, c[:, :4, :]).transpose(0, 2, 1)   # P H^T S^-1, (k, 8, 4)
        self.mean[rows] = m + np.einsum("kij,kj->ki", gain, z - m[:, :4])
        self.cov[rows] = c - gain @ c[:, :4, :]

    def boxes(self, rows: np.ndarray | None = None) -> np.ndarray:
        return to_xywh(self.mean if rows is None else self.mean[rows])


def motion_tracker(detections: MOTData, *, iou_threshold: float = 0.3, max_age: int = 10) -> np.ndarray:
    """Track ids of every detection by Kalman-predicted IoU (global order).

    Every frame, each track seen within ``max_age`` frames is predicted forward and matched
    to the detections by a linear sum assignment on ``1 − IoU(predicted, detection)``; a
    match needs IoU of at least ``iou_threshold``. Unmatched detections start tracks. Unlike
    :func:`~.baseline.hungarian_tracker`, a person who walks on while unseen is still found
    where the motion says.
    """
    labels = np.full(len(detections), -1, dtype=np.int64)
    kalman = BoxKalman()
    last_frame = np.zeros(0, dtype=np.int64)
    if not len(detections):
        return labels
    lo, hi = detections.frame_range
    starts = np.searchsorted(detections.frames, np.arange(lo, hi + 2))
    for frame in range(lo, hi + 1):
        rows = np.arange(starts[frame - lo], starts[frame - lo + 1])
        alive = np.flatnonzero(frame - last_frame <= max_age)
        kalman.predict(alive)
        matched = np.zeros(len(rows), dtype=bool)
        if len(alive) and len(rows):
            boxes = detections.boxes[rows]
            iou = box_iou(kalman.boxes(alive)[:, None], boxes[None])
            tracks, dets = min_cost_assignment(-iou)
            good = iou[tracks, dets] >= iou_threshold
            tracks, dets = alive[tracks[good]], dets[good]
            kalman.update(tracks, boxes[dets])
            labels[rows[dets]] = tracks
            last_frame[tracks] = frame
            matched[dets] = True
        new = rows[~matched]
        labels[new] = len(last_frame) + np.arange(len(new))
        kalman.add(detections.boxes[new])
        last_frame = np.concatenate([last_frame, np.full(len(new), frame)])
    return labels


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
