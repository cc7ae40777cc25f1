"""Boxes in images: IoU, a minimum-cost assignment, a constant-velocity Kalman filter over
many boxes at once, and the SORT-style tracker built on them. Any family that links
detections over frames uses these (the tracking family's warm start and baseline, the
robots family's tracklets).

Boxes are ``(left, top, w, h)``; they move as ``(cx, cy, w, h)`` with constant velocity;
process and measurement noise are proportional to the box height (the usual setting of
SORT-style trackers), so the filter behaves alike for near and far objects.
"""

from __future__ import annotations

import numpy as np

from qvision.errors import ValidationError

__all__ = ["box_iou", "min_cost_assignment", "BoxKalman", "track_boxes", "to_xywh", "to_cxcywh"]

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


def box_iou(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """IoU of corresponding (left, top, width, height) boxes, or of all pairs for 2-D inputs
    of different lengths via broadcasting (``first[:, None]`` against ``second[None]``)."""
    lo = np.maximum(first[..., :2], second[..., :2])
    hi = np.minimum(first[..., :2] + first[..., 2:], second[..., :2] + second[..., 2:])
    inter = np.prod(np.clip(hi - lo, 0, None), axis=-1)
    union = np.prod(first[..., 2:], axis=-1) + np.prod(second[..., 2:], axis=-1) - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def min_cost_assignment(cost) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of a minimum-cost assignment that uses every row or every column
    (whichever side is smaller), rows ascending, as ``linear_sum_assignment`` returns them.

    >>> rows, cols = min_cost_assignment([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0]])
    >>> rows.tolist(), cols.tolist()
    ([0, 1], [1, 0])
    """
    # scipy.optimize.linear_sum_assignment solves the same problem, but importing
    # scipy.optimize takes 0.3-0.4 s here (a fifth of a short `qvision track`); csgraph 0.1 s.
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    cost = np.asarray(cost, dtype=float)
    if cost.ndim != 2:
        raise ValueError(f"cost must be a matrix, got shape {cost.shape}")
    if cost.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if not np.isfinite(cost).all():
        raise ValueError("cost holds NaN or infinite entries")
    flip = cost.shape[0] > cost.shape[1]
    matrix = cost.T if flip else cost
    # csgraph reads a stored zero as a missing edge: shift every entry above zero (a
    # constant added to all entries leaves the optimum where it is, as every assignment
    # has the same number of pairs).
    shifted = matrix - matrix.min() + 1.0
    rows = np.arange(matrix.shape[0])
    cols = min_weight_full_bipartite_matching(csr_matrix(shifted))[1].astype(np.int64)
    if flip:
        order = np.argsort(cols)
        return cols[order], rows[order]
    return rows, cols


def track_boxes(frames, boxes, *, iou_threshold: float = 0.3, max_age: int = 10,
                margins: bool = False):
    """Track ids of boxes ``(N, 4)`` in frames ``(N,)`` (sorted) by Kalman-predicted IoU.

    Every frame, each track seen within ``max_age`` frames is predicted forward and matched
    to the frame's boxes by a linear sum assignment on ``1 − IoU(predicted, box)``; a match
    needs IoU of at least ``iou_threshold``. Unmatched boxes start tracks. Where two
    similar objects cross, the assignment follows the motion and may swap them, as any
    tracker without appearance does. ``margins``: also return how clearly each box got its
    track, in [0, 1]: the IoU of its match over the best rival (another track's prediction
    on the box, another box on the track's prediction) and over the threshold, in units of
    ``1 − threshold`` (a match barely over the threshold, as jittered boxes give, was a
    guess); for a box that started a track, the threshold over its best IoU with a
    prediction, in units of the threshold.

    Examples
    --------
    >>> frames = np.array([0, 0, 1, 1, 2])
    >>> boxes = np.array([[0, 0, 10, 20], [50, 0, 10, 20], [1, 0, 10, 20], [51, 0, 10, 20], [2, 0, 10, 20]])
    >>> track_boxes(frames, boxes).tolist()
    [0, 1, 0, 1, 0]
    """
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    if len(frames) != len(boxes) or (len(frames) > 1 and (np.diff(frames) < 0).any()):
        raise ValidationError("frames", "are unsorted or not one per box", "give one frame per box, in order")
    labels = np.full(len(frames), -1, dtype=np.int64)
    margin = np.ones(len(frames))
    kalman = BoxKalman()
    last_frame = np.zeros(0, dtype=np.int64)
    if not len(frames):
        return labels
    lo, hi = int(frames.min()), int(frames.max())
    starts = np.searchsorted(frames, np.arange(lo, hi + 2))
    for frame in range(lo, hi + 1):
        rows = np.arange(starts[frame - lo], starts[frame - lo + 1])
        alive = np.flatnonzero(frame - last_frame <= max_age)
        kalman.predict(alive)
        matched = np.zeros(len(rows), dtype=bool)
        if len(alive) and len(rows):
            seen = boxes[rows]
            iou = box_iou(kalman.boxes(alive)[:, None], seen[None])
            tracks, dets = min_cost_assignment(-iou)
            good = iou[tracks, dets] >= iou_threshold
            if margins:
                margin[rows] = _match_margins(iou, tracks[good], dets[good], iou_threshold)
            tracks, dets = alive[tracks[good]], dets[good]
            kalman.update(tracks, seen[dets])
            labels[rows[dets]] = tracks
            last_frame[tracks] = frame
            matched[dets] = True
        new = rows[~matched]
        labels[new] = len(last_frame) + np.arange(len(new))
        kalman.add(boxes[new])
        last_frame = np.concatenate([last_frame, np.full(len(new), frame)])
    return (labels, margin) if margins else labels


def _match_margins(iou: np.ndarray, tracks: np.ndarray, dets: np.ndarray, threshold: float) -> np.ndarray:
    """How clearly each box of a frame got its track, in [0, 1]: the IoU of its match over
    the best rival (another track for the box, another box for the track) and over the
    threshold, in units of ``1 − threshold``; for a box that started a track, the
    threshold over its best IoU with any track, in units of the threshold."""
    best_track = iou.max(axis=0)
    out = np.clip((threshold - best_track) / threshold, 0.0, 1.0)
    if len(dets):
        own = iou[tracks, dets]
        columns = iou[:, dets].copy()
        columns[tracks, np.arange(len(dets))] = -np.inf
        rival_track = columns.max(axis=0, initial=0.0)
        others = iou[tracks].copy()
        others[np.arange(len(dets)), dets] = -np.inf
        rival_box = others.max(axis=1, initial=0.0)
        out[dets] = np.clip((own - np.maximum(np.maximum(rival_track, rival_box), threshold)) / (1.0 - threshold),
                            0.0, 1.0)
    return out
