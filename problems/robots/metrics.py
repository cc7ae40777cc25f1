"""Mean Player Identification Recall (thesis eq. 5.9).

For every frame with annotated robots, the output boxes (boxes of tracklets that were
assigned a robot) are matched one-to-one to the annotated boxes at IoU >= 0.5, maximising
the summed IoU (Hungarian). ``TP_t`` counts annotated boxes matched to an output box that
carries the right robot id; every other annotated box of the frame — matched to a wrong id,
or not matched at all — counts in ``FN_t``. MPIR is the mean of ``TP_t / (TP_t + FN_t)``
over the frames with at least one annotated box.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from qvision.errors import ValidationError

from .game import Game

__all__ = ["MPIRScorer", "mpir", "match_boxes", "box_iou_pairs"]

IOU_THRESHOLD = 0.5


def box_iou_pairs(frame_a, box_a, frame_b, box_b, threshold: float = IOU_THRESHOLD):
    """All same-frame pairs ``(i, j, iou)`` of boxes ``a[i]``, ``b[j]`` with IoU >= threshold."""
    frame_a, frame_b = np.asarray(frame_a), np.asarray(frame_b)
    order_b = np.argsort(frame_b, kind="stable")
    sorted_b = frame_b[order_b]
    lo = np.searchsorted(sorted_b, frame_a, "left")
    hi = np.searchsorted(sorted_b, frame_a, "right")
    counts = hi - lo
    i = np.repeat(np.arange(len(frame_a)), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    j = order_b[np.repeat(lo, counts) + offsets]
    a, b = box_a[i], box_b[j]
    w = np.clip(np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0, None)
    h = np.clip(np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0, None)
    inter = w * h
    iou = inter / (a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter)
    keep = iou >= threshold
    return i[keep], j[keep], iou[keep]


class MPIRScorer:
    """MPIR of many labellings of one game's boxes; the IoU pairs are found once.

    Parameters
    ----------
    game : Game
        Must carry ground truth.
    """

    def __init__(self, game: Game):
        if game.truth is None:
            raise ValidationError("game", f"{game.name} has no ground truth (gt.csv)",
                                  "score only games with annotations")
        self.game = game
        t, g = game.tracklets, game.truth
        self.box, self.gt, self.iou = box_iou_pairs(t.frame, t.box, g.frame, g.box)
        self.frame = t.frame[self.box]
        self.gt_robot = g.robot[self.gt]
        self.gt_per_frame = np.bincount(g.frame, minlength=game.num_frames)
        self.annotated = self.gt_per_frame > 0

    def matches(self, box_robot: np.ndarray) -> np.ndarray:
        """Indices into the IoU pairs of the one-to-one matching of the output boxes."""
        kept = np.flatnonzero(box_robot[self.box] >= 0)
        boxes, gts = self.box[kept], self.gt[kept]
        clash = np.zeros(len(kept), dtype=bool)
        for ids in (boxes, gts):
            _, inverse, counts = np.unique(ids, return_inverse=True, return_counts=True)
            clash |= counts[inverse] > 1
        if not clash.any():
            return kept
        # Only frames where one box overlaps two annotations (or the reverse) need Hungarian.
        frames = np.unique(self.frame[kept[clash]])
        chosen = [kept[~np.isin(self.frame[kept], frames)]]
        for f in frames:
            here = kept[self.frame[kept] == f]
            rows, row_ix = np.unique(self.box[here], return_inverse=True)
            cols, col_ix = np.unique(self.gt[here], return_inverse=True)
            weight = np.zeros((len(rows), len(cols)))
            weight[row_ix, col_ix] = self.iou[here]
            r, c = linear_sum_assignment(weight, maximize=True)
            lookup = {(a, b): k for k, (a, b) in enumerate(zip(row_ix, col_ix))}
            chosen.append(here[[lookup[(a, b)] for a, b in zip(r, c) if (a, b) in lookup]])
        return np.concatenate(chosen)

    def score(self, box_robot) -> float:
        """MPIR of a robot id per box (``-1``: the box is not output)."""
        box_robot = np.asarray(box_robot)
        if box_robot.shape != self.game.tracklets.frame.shape:
            raise ValidationError("box_robot", f"has shape {box_robot.shape}, expected "
                                  f"{self.game.tracklets.frame.shape}", "give one robot id per box")
        m = self.matches(box_robot)
        right = box_robot[self.box[m]] == self.gt_robot[m]
        tp = np.bincount(self.frame[m][right], minlength=self.game.num_frames)
        return float(np.mean(tp[self.annotated] / self.gt_per_frame[self.annotated])) if self.annotated.any() else 0.0

    def score_tracklets(self, tracklet_robot) -> float:
        """MPIR of a robot id per tracklet (``-1``: unassigned)."""
        tracklet_robot = np.asarray(tracklet_robot)
        return self.score(tracklet_robot[self.game.tracklets.tracklet])


def mpir(game: Game, tracklet_robot) -> float:
    """MPIR (eq. 5.9) of a robot id per tracklet of ``game``."""
    return MPIRScorer(game).score_tracklets(tracklet_robot)


def match_boxes(game: Game) -> np.ndarray:
    """The annotated robot each tracklet box matches (every box output), ``-1`` if none."""
    scorer = MPIRScorer(game)
    everything = np.zeros(len(game.tracklets.frame), dtype=np.int64)
    m = scorer.matches(everything)
    out = np.full(len(everything), -1)
    out[scorer.box[m]] = scorer.gt_robot[m]
    return out
