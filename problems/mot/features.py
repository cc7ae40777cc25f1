"""Pair features of detections and the learned similarity that maps them to [-1, 1]."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qvision.boxes import box_iou  # noqa: F401  (re-exported: the family's box geometry)
from qvision.errors import ValidationError
from qvision.files import write_text_atomic

from .motchallenge import MOTData

__all__ = ["FEATURES", "candidate_pairs", "same_frame_pairs", "overlapping_track_pairs", "pairs_in_ranges", "box_iou", "occluded", "pair_features", "SimilarityModel",
           "default_model", "DEFAULT_MODEL_PATH"]

# No detector confidence among them: what a score means differs from detector to detector (all
# equal, absent, mis-calibrated). (measured: docs/guide/defaults.md)
FEATURES = ("iou", "centre_distance", "height_ratio", "frame_gap", "predicted_iou")
DEFAULT_MODEL_PATH = Path(__file__).with_name("data") / "similarity_logistic.json"


def candidate_pairs(frames: np.ndarray, max_gap: int) -> tuple[np.ndarray, np.ndarray]:
    """All detection pairs ``a < b`` with ``0 < frame_b − frame_a <= max_gap`` (frames sorted)."""
    frames = np.asarray(frames)
    start = np.searchsorted(frames, frames, side="right")          # first of a later frame
    stop = np.searchsorted(frames, frames + max_gap, side="right")
    return pairs_in_ranges(start, stop)


def same_frame_pairs(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All pairs ``a < b`` of detections in one frame (frames sorted)."""
    frames = np.asarray(frames)
    return pairs_in_ranges(np.arange(1, len(frames) + 1), np.searchsorted(frames, frames, side="right"))


def overlapping_track_pairs(labels, frames, boxes, min_iou: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)`` of detections on two different tracks (``labels`` ``>= 0``) in one
    frame whose boxes overlap by IoU more than ``min_iou``: where a track sits on another
    (a double box) or two tracks cross."""
    labels = np.asarray(labels, dtype=np.int64)
    on = np.flatnonzero(labels >= 0)
    order = on[np.argsort(np.asarray(frames)[on], kind="stable")]  # each frame a contiguous run
    a, b = same_frame_pairs(np.asarray(frames)[order])
    a, b = order[a], order[b]
    boxes = np.asarray(boxes, dtype=float)
    keep = (labels[a] != labels[b]) & (box_iou(boxes[a], boxes[b]) > min_iou)
    return a[keep], b[keep]


def pairs_in_ranges(start: np.ndarray, stop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)`` with ``start[a] <= b < stop[a]``, in order of ``a`` then ``b``."""
    counts = np.maximum(stop - start, 0)
    a = np.repeat(np.arange(len(start)), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return a, np.repeat(start, counts) + offsets


def occluded(frames: np.ndarray, boxes: np.ndarray, share: float) -> np.ndarray:
    """Mask of the boxes covered by more than ``share`` of their area by a nearer box of
    their frame (lower feet: a camera that looks down on the scene); frames sorted.

    >>> occluded(np.array([1, 1]), np.array([[0.0, 0, 10, 20], [2, 5, 10, 20]]), 0.5).tolist()
    [True, False]
    """
    frames = np.asarray(frames)
    hidden = np.zeros(len(frames), dtype=bool)
    bounds = np.searchsorted(frames, np.unique(frames))
    for lo, hi in zip(bounds, np.r_[bounds[1:], len(frames)]):  # one step per frame
        box = boxes[lo:hi]
        if len(box) < 2:
            continue
        top = np.maximum(box[:, None, :2], box[None, :, :2])
        bottom = np.minimum(box[:, None, :2] + box[:, None, 2:], box[None, :, :2] + box[None, :, 2:])
        area = np.maximum(np.prod(box[:, 2:], axis=-1), 1e-9)
        covered = np.prod(np.clip(bottom - top, 0, None), axis=-1) / area[:, None]
        feet = box[:, 1] + box[:, 3]
        hidden[lo:hi] = ((covered > share) & (feet[None, :] > feet[:, None])).any(axis=1)
    return hidden


def pair_features(data: MOTData, a: np.ndarray, b: np.ndarray, gap_scale: int,
                  velocity: np.ndarray | None = None) -> np.ndarray:
    """``(m, 5)`` features of pairs: IoU, centre distance over mean height, height ratio,
    frame gap over ``gap_scale``, and the predicted IoU: each box moved across the gap by its own velocity (``velocity``,
    ``(N, 4)`` per frame; default: from the :func:`~.motion.motion_tracker` tracks, see
    :func:`~.motion.track_velocities`), the better of the two directions."""
    from .motion import motion_tracker, to_cxcywh, to_xywh, track_velocities

    if velocity is None:
        velocity = track_velocities(data, motion_tracker(data))
    ba, bb = data.boxes[a], data.boxes[b]
    sa, sb = to_cxcywh(ba), to_cxcywh(bb)
    height = (ba[:, 3] + bb[:, 3]) / 2
    distance = np.linalg.norm(sa[:, :2] - sb[:, :2], axis=1) / np.maximum(height, 1e-6)
    ratio = np.minimum(ba[:, 3], bb[:, 3]) / np.maximum(np.maximum(ba[:, 3], bb[:, 3]), 1e-6)
    steps = data.frames[b] - data.frames[a]
    forward = to_xywh(sa + velocity[a] * steps[:, None])
    backward = to_xywh(sb - velocity[b] * steps[:, None])
    predicted = np.maximum(box_iou(forward, bb), box_iou(backward, ba))
    return np.column_stack([box_iou(ba, bb), distance, ratio, steps / gap_scale, predicted])


def _expand(features: np.ndarray) -> np.ndarray:
    """Features with their pairwise products (a quadratic logistic model)."""
    i, j = np.triu_indices(features.shape[1])
    return np.hstack([features, features[:, i] * features[:, j]])


@dataclass
class SimilarityModel:
    """Logistic regression on pair features; ``score = 2·p(same object) − 1``."""

    mean: list[float]
    scale: list[float]
    coef: list[float]
    intercept: float
    max_gap: int
    trained_on: list[str] = field(default_factory=list)
    features: tuple[str, ...] = FEATURES
    metrics: dict[str, Any] = field(default_factory=dict)

    def score(self, features: np.ndarray) -> np.ndarray:
        x = (_expand(np.asarray(features, dtype=float)) - self.mean) / self.scale
        return 2.0 / (1.0 + np.exp(-(x @ np.asarray(self.coef) + self.intercept))) - 1.0

    def similarity(self, data: MOTData, max_gap: int | None = None,
                   velocity: np.ndarray | None = None) -> np.ndarray:
        """``(m, 3)`` rows ``(a, b, score)`` for every pair within ``max_gap`` frames.

        The frame-gap feature is scaled by the gap the model was trained with, whatever
        ``max_gap`` is asked for here. ``velocity``: see :func:`pair_features`.
        """
        a, b = candidate_pairs(data.frames, max_gap or self.max_gap)
        scores = self.score(pair_features(data, a, b, self.max_gap, velocity)) if len(a) else np.zeros(0)
        return np.column_stack([a, b, scores])

    @classmethod
    def train(cls, sequences: dict[str, MOTData], max_gap: int = 10, *, C: float = 1.0,
              seed: int = 0) -> "SimilarityModel":
        """Fit on labelled detections (ids >= 0 are objects; -1 never matches)."""
        from sklearn.linear_model import LogisticRegression

        xs, ys = [], []
        for data in sequences.values():
            a, b = candidate_pairs(data.frames, max_gap)
            xs.append(_expand(pair_features(data, a, b, max_gap)))
            ys.append((data.ids[a] == data.ids[b]) & (data.ids[a] >= 0))
        x, y = np.vstack(xs), np.concatenate(ys)
        if y.all() or not y.any():
            raise ValidationError("sequences", "give pairs of only one class",
                                  "train on sequences with several objects and ids")
        mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-9
        fit = LogisticRegression(C=C, class_weight="balanced", max_iter=5000,
                                 random_state=seed).fit((x - mean) / scale, y)
        accuracy = float(fit.score((x - mean) / scale, y))
        return cls(mean.tolist(), scale.tolist(), fit.coef_[0].tolist(), float(fit.intercept_[0]),
                   int(max_gap), sorted(sequences), FEATURES,
                   {"train_pairs": int(len(y)), "positive_pairs": int(y.sum()),
                    "train_accuracy": accuracy})

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        write_text_atomic(path, json.dumps(asdict(self), indent=1))  # a kill keeps the old file
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SimilarityModel":
        path = Path(path)
        if not path.exists():
            raise ValidationError("model", f"{path} does not exist",
                                  "train one with SimilarityModel.train(...).save(path)")
        if path.is_dir():
            raise ValidationError("model", f"{path} is a folder", "give a model JSON file")
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValidationError("model", f"{path} is not valid JSON ({error})",
                                  "give a file written by SimilarityModel.save") from None
        if not isinstance(data, dict):
            raise ValidationError("model", f"{path} is not a model object",
                                  "give a file written by SimilarityModel.save")
        data["features"] = tuple(data.get("features", FEATURES))
        if data["features"] != FEATURES:
            raise ValidationError("model", f"uses features {data['features']}",
                                  f"this qvision computes {FEATURES}; retrain the model")
        try:
            model = cls(**data)
            model.score(np.zeros((1, len(FEATURES))))  # the weights fit the features
        except (TypeError, ValueError) as error:
            raise ValidationError("model", f"{path} has malformed fields ({error})",
                                  "give a file written by SimilarityModel.save") from None
        return model


def default_model() -> SimilarityModel:
    """The shipped logistic model (see ``benchmarks/train_similarity.py`` and the model's
    ``trained_on``)."""
    return SimilarityModel.load(DEFAULT_MODEL_PATH)
