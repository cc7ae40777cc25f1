"""Mean Player Identification Recall (thesis eq. 5.9).

For every frame with annotated robots, the output boxes (boxes of tracklets that were
assigned a robot) are matched one-to-one to the annotated boxes at IoU >= 0.5, maximising
the summed IoU (Hungarian). ``TP_t`` counts annotated boxes matched to an output box that
carries the right robot id; every other annotated box of the frame — matched to a wrong id,
or not matched at all — counts in ``FN_t``. MPIR is the mean of ``TP_t / (TP_t + FN_t)``
over the frames with at least one annotated box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from qvision.errors import ValidationError

from .game import Game

__all__ = ["MPIRScorer", "mpir", "match_boxes", "box_iou_pairs", "TrackletQuality", "tracklet_quality", "majority_robots"]

IOU_THRESHOLD = 0.5
SWITCH_RUN = 5  # matched boxes a robot must hold on a tracklet to count in a switch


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

    def per_frame(self, box_robot) -> np.ndarray:
        """Share of each frame's annotated robots identified right (NaN where none is
        annotated): MPIR over time."""
        box_robot = np.asarray(box_robot)
        if box_robot.shape != self.game.tracklets.frame.shape:
            raise ValidationError("box_robot", f"has shape {box_robot.shape}, expected "
                                  f"{self.game.tracklets.frame.shape}", "give one robot id per box")
        m = self.matches(box_robot)
        right = box_robot[self.box[m]] == self.gt_robot[m]
        tp = np.bincount(self.frame[m][right], minlength=self.game.num_frames)
        out = np.full(self.game.num_frames, np.nan)
        out[self.annotated] = tp[self.annotated] / self.gt_per_frame[self.annotated]
        return out

    def score(self, box_robot) -> float:
        """MPIR of a robot id per box (``-1``: the box is not output): the mean of
        :meth:`per_frame` over the annotated frames."""
        share = self.per_frame(box_robot)
        return float(np.mean(share[self.annotated])) if self.annotated.any() else 0.0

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


def majority_robots(ids: np.ndarray, box_robot: np.ndarray, count: int, num_robots: int):
    """Per id ``0..count-1``, the robot most of its boxes match (``-1`` where none does),
    and the vote counts ``(count, num_robots)``: boxes with ``box_robot`` (``-1``: none)
    grouped by ``ids``."""
    known = box_robot >= 0
    votes = np.zeros((count, num_robots))
    np.add.at(votes, (ids[known], box_robot[known]), 1)
    return np.where(votes.sum(axis=1) > 0, votes.argmax(axis=1), -1), votes


@dataclass(frozen=True)
class TrackletQuality:
    """How a game's tracklets relate to its ground truth.

    Attributes
    ----------
    purity : float
        Share of the matched boxes that lie on their tracklet's majority robot.
    impure : float
        Share of the tracklets (with a matched box) with at least one identity switch.
    switches_per_minute : float
        Identity switches: changes of robot between runs of at least ``SWITCH_RUN``
        matched boxes of one tracklet.
    length : (3,) array
        Tracklet length in frames: median, 10th and 90th percentile.
    tracklets : int
    """

    purity: float
    impure: float
    switches_per_minute: float
    length: np.ndarray
    tracklets: int

    def to_dict(self) -> dict:
        return {"purity": self.purity, "impure": self.impure, "switches_per_minute": self.switches_per_minute,
                "length_median": float(self.length[0]), "length_p10": float(self.length[1]),
                "length_p90": float(self.length[2]), "tracklets": self.tracklets}


def tracklet_quality(game: Game) -> TrackletQuality:
    """Purity, switch rate and lengths of ``game``'s tracklets against its ground truth
    (boxes matched to annotations as :func:`match_boxes` does)."""
    t = game.tracklets
    robot = match_boxes(game)
    known = robot >= 0
    _, votes = majority_robots(t.tracklet, robot, t.num_tracklets, game.log.num_robots)
    seen = votes.sum(axis=1) > 0
    # Rows are sorted by tracklet, then frame. A switch is a change of robot between runs of
    # at least SWITCH_RUN matched boxes of one tracklet: in a crowd a box can match the
    # neighbour's annotation for a frame or two without the tracker having swapped anyone.
    tracklet, matched = t.tracklet[known], robot[known]
    start = np.r_[True, (tracklet[1:] != tracklet[:-1]) | (matched[1:] != matched[:-1])]
    run_of = np.flatnonzero(start)
    run_length = np.diff(np.r_[run_of, len(matched)])
    long_runs = run_of[run_length >= SWITCH_RUN]
    switched = (tracklet[long_runs][1:] == tracklet[long_runs][:-1]) & (matched[long_runs][1:] != matched[long_runs][:-1])
    switches = int(switched.sum())
    impure = np.unique(tracklet[long_runs][1:][switched])
    lengths = np.diff(t.bounds()) if t.num_tracklets else np.zeros(1)
    return TrackletQuality(purity=float(votes.max(axis=1).sum() / max(votes.sum(), 1)),
                           impure=len(impure) / max(int(seen.sum()), 1),
                           switches_per_minute=switches / max(game.duration / 60.0, 1e-9),
                           length=np.percentile(lengths, [50, 10, 90]), tracklets=t.num_tracklets)
