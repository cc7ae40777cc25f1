"""A frame-to-frame Hungarian tracker on IoU, the classical baseline of ``qvision track``."""

from __future__ import annotations

import numpy as np

from qvision.boxes import min_cost_assignment

from .features import box_iou
from .motchallenge import MOTData

__all__ = ["hungarian_tracker"]


def hungarian_tracker(detections: MOTData, *, iou_threshold: float = 0.3,
                      max_age: int = 10) -> np.ndarray:
    """Track ids for every detection (global order).

    In each frame, tracks seen within ``max_age`` frames are matched to the detections by a
    linear sum assignment on ``1 − IoU`` against their last box; a match needs IoU of at
    least ``iou_threshold``. Unmatched detections start new tracks.
    """
    labels = np.full(len(detections), -1, dtype=np.int64)
    last_box = np.zeros((0, 4))
    last_frame = np.zeros(0, dtype=np.int64)
    for frame in np.unique(detections.frames):
        rows = np.flatnonzero(detections.frames == frame)
        boxes = detections.boxes[rows]
        alive = np.flatnonzero(frame - last_frame <= max_age)
        matched = np.zeros(len(rows), dtype=bool)
        if len(alive) and len(rows):
            iou = box_iou(last_box[alive][:, None], boxes[None])
            tracks, dets = min_cost_assignment(1.0 - iou)
            good = iou[tracks, dets] >= iou_threshold
            for t, d in zip(alive[tracks[good]], dets[good]):
                labels[rows[d]] = t
                last_box[t], last_frame[t] = boxes[d], frame
                matched[d] = True
        new = np.flatnonzero(~matched)
        labels[rows[new]] = len(last_box) + np.arange(len(new))
        last_box = np.vstack([last_box, boxes[new]])
        last_frame = np.concatenate([last_frame, np.full(len(new), frame)])
    return labels
