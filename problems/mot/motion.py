"""The motion tracker of ``qvision track`` (its warm start and baseline:
:func:`qvision.boxes.track_boxes`, a constant-velocity Kalman filter over all tracks at
once) on tracking data, and per-detection velocities for the pair features."""

from __future__ import annotations

import numpy as np

from qvision.boxes import BoxKalman, to_cxcywh, to_xywh, track_boxes

from .config import (
    AUTO_MOTION_MISSED,
    AUTO_MOTION_WEIGHT,
    DEFAULT_HORIZON,
    HIGH_MISS_HORIZON,
)
from .kinematics import track_spans
from .motchallenge import MOTData

__all__ = ["BoxKalman", "motion_tracker", "track_velocities", "blend_motion", "missed_share", "auto_motion_weight",
           "auto_horizon",
           "to_xywh", "to_cxcywh"]


def motion_tracker(detections: MOTData, *, iou_threshold: float = 0.3, max_age: int = 10,
                   margins: bool = False):
    """Track ids of every detection by Kalman-predicted IoU (global order):
    :func:`qvision.boxes.track_boxes` on the detections. Unlike
    :func:`~.baseline.hungarian_tracker`, a person who walks on while unseen is still found
    where the motion says. ``margins``: also how clearly each detection got its track
    (``(labels, margins)``, see :func:`qvision.boxes.track_boxes`).
    """
    return track_boxes(detections.frames, detections.boxes, iou_threshold=iou_threshold, max_age=max_age,
                       margins=margins)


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


def blend_motion(similarity: np.ndarray, labels: np.ndarray, weight: float, frames=None,
                 margins=None) -> np.ndarray:
    """Pair scores ``(i, j, s)`` moved towards the motion tracker's answer by ``weight``.

    ``s' = (1 − weight)·s + weight·m`` with ``m = +c`` where ``labels`` (the motion
    tracker's tracks) put ``i`` and ``j`` on one track, ``−c`` where they put them on two
    tracks that are both alive at some frame (``frames``: each detection's; without them,
    any two tracks), and ``0`` otherwise: two tracks one after the other may be one person
    the tracker lost, and a pair with an untracked side (``−1``) carries no evidence.
    ``c = min(margin_i, margin_j)``: how clearly the tracker matched both (``margins``, from
    :func:`motion_tracker`; 1 without them), so that where it had to guess (jittered boxes,
    two predictions on one box) the pair features decide. Pair features see a few frames;
    the Kalman filter has followed each person since they appeared, which is what tells two
    people of one size apart while they pass each other unseen in turns.

    >>> pairs = np.array([[0, 1, 0.8], [0, 2, 0.8], [0, 3, 0.8]])
    >>> blend_motion(pairs, np.array([0, 0, 1, 2]), 0.25, frames=np.array([1, 2, 2, 3]))[:, 2].round(6).tolist()
    [0.85, 0.35, 0.6]
    """
    out = np.array(similarity, dtype=float, copy=True).reshape(-1, 3)
    if not weight or not len(out):
        return out
    labels = np.asarray(labels, dtype=np.int64)
    i, j = out[:, 0].astype(np.int64), out[:, 1].astype(np.int64)
    a, b = labels[i], labels[j]
    tracked = (a >= 0) & (b >= 0)
    apart = tracked & (a != b)
    if frames is not None and tracked.any():
        ids, first, last = track_spans(labels, frames)
        # an untracked side (-1) lands on track 0 here; ``apart`` is already False there
        ta, tb = np.searchsorted(ids, a), np.searchsorted(ids, b)
        apart &= (first[ta] <= last[tb]) & (first[tb] <= last[ta])
    agreement = np.where(tracked & (a == b), 1.0, np.where(apart, -1.0, 0.0))
    if margins is not None:
        margins = np.asarray(margins, dtype=float)
        agreement *= np.minimum(margins[i], margins[j])
    out[:, 2] = (1.0 - weight) * out[:, 2] + weight * agreement
    return out


def missed_share(labels, frames, min_boxes: int = 5) -> float:
    """Share of the frames inside tracks that have no box: the detector's miss rate as the
    tracks (e.g. :func:`motion_tracker`'s) see it, read from the detections alone.

    Each track of at least ``min_boxes`` boxes counts ``(span − boxes) / span`` (``span``:
    frames from its first to its last), weighted by its boxes; shorter tracks (false
    positives, fragments) and untracked boxes (``−1``) are left out, and 0 where no track is
    that long. Gaps longer than the tracker's ``max_age`` break a track, so long bursts of
    misses read as fewer misses than they are.

    >>> missed_share([0, 0, 0, 0, 0, 1, -1], [1, 2, 4, 6, 8, 3, 5])  # track 0: 5 boxes over 8 frames
    0.375
    """
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    ids, first, last = track_spans(labels, frames)
    if not len(ids):
        return 0.0
    on = labels >= 0
    boxes = np.bincount(np.searchsorted(ids, labels[on]), minlength=len(ids))
    span = last - first + 1
    long = boxes >= min_boxes
    if not long.any():
        return 0.0
    return float(np.average((span[long] - boxes[long]) / span[long], weights=boxes[long]))


def auto_horizon(labels, frames) -> int:
    """The re-identification horizon ``qvision track`` uses by default:
    :data:`~.config.HIGH_MISS_HORIZON` where the motion tracks (``labels``) miss more than
    :data:`~.config.AUTO_MOTION_MISSED` of their frames (:func:`missed_share`), else
    :data:`~.config.DEFAULT_HORIZON`.

    >>> auto_horizon([0, 0, 0, 0, 0], [1, 2, 3, 4, 5]), auto_horizon([0] * 5, [1, 3, 5, 7, 9])
    (40, 30)
    """
    return HIGH_MISS_HORIZON if missed_share(labels, frames) > AUTO_MOTION_MISSED else DEFAULT_HORIZON


def auto_motion_weight(labels, frames) -> float:
    """The motion weight ``qvision track`` uses by default: :data:`~.config.AUTO_MOTION_WEIGHT`
    where the motion tracks (``labels``) miss more than
    :data:`~.config.AUTO_MOTION_MISSED` of their frames (:func:`missed_share`), else 0.

    >>> auto_motion_weight([0, 0, 0, 0, 0], [1, 2, 3, 4, 5]), auto_motion_weight([0] * 5, [1, 3, 5, 7, 9])
    (0.0, 0.3)
    """
    return AUTO_MOTION_WEIGHT if missed_share(labels, frames) > AUTO_MOTION_MISSED else 0.0
