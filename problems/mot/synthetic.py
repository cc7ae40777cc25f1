"""Synthetic tracking scenarios of thesis 6.4.1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvision.errors import ValidationError

from .config import DEFAULT_BETA, DEFAULT_MAX_GAP
from .model import FrameAssignmentMOT

__all__ = ["SyntheticScenario", "synthetic_scenario"]


@dataclass(frozen=True)
class SyntheticScenario:
    """A generated scenario: the problem and the object behind every detection."""

    problem: FrameAssignmentMOT
    objects: np.ndarray  # (N,) object id of every detection, global order
    sigma: float
    seed: int | None

    def true_labels(self) -> np.ndarray:
        """Ground truth as per-detection track labels (object ids)."""
        return self.objects.copy()


def synthetic_scenario(frames: int = 5, detections: int = 3, *, sigma: float = 0.2,
                       max_gap: int = DEFAULT_MAX_GAP, num_tracks: int | None = None, match: float = 0.8,
                       mismatch: float = -0.8, beta: float = DEFAULT_BETA,
                       seed: int | None = None) -> SyntheticScenario:
    """``detections`` objects seen in every one of ``frames`` frames, in random order.

    Pairs within ``max_gap`` frames score ``match`` for the same object and ``mismatch``
    otherwise, plus Gaussian noise of standard deviation ``sigma`` (variance ``σ²``, as in
    the thesis), then truncated to ``[-1, 1]``. ``num_tracks`` defaults to ``detections + 1``
    (the thesis' setting of 4 tracks for 3 detections).
    """
    if frames < 1 or detections < 0 or sigma < 0:
        raise ValidationError("frames/detections/sigma", "must be positive (sigma >= 0)",
                              "use frames >= 1, detections >= 0, sigma >= 0")
    rng = np.random.default_rng(seed)
    objects = np.concatenate([rng.permutation(detections) for _ in range(frames)])
    frame_of = np.repeat(np.arange(frames), detections)
    a, b = np.triu_indices(len(objects), 1)
    gap = frame_of[b] - frame_of[a]
    a, b = a[(gap > 0) & (gap <= max_gap)], b[(gap > 0) & (gap <= max_gap)]
    scores = np.where(objects[a] == objects[b], match, mismatch)
    scores = np.clip(scores + rng.normal(0.0, sigma, size=len(scores)), -1.0, 1.0)
    problem = FrameAssignmentMOT([detections] * frames, np.column_stack([a, b, scores]),
                                 num_tracks or detections + 1, max_gap=max_gap, beta=beta)
    return SyntheticScenario(problem, objects, sigma, seed)
