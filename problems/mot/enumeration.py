"""Enumeration of the frame-assignment feasible set: per-frame partial injections."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence

import numpy as np

from qvision.program import product_chunks

__all__ = ["FrameAssignments", "frame_options", "frame_option_count"]


def frame_options(num_detections: int, num_tracks: int) -> np.ndarray:
    """Every feasible assignment of one frame as track labels per detection.

    Rows are ``(num_detections,)`` labels: a real track ``0..T-1`` or ``T`` (false
    positive), no real track used twice. Tracks left without a detection hold the dummy
    detection. Count: ``Σ_k C(D, k) · T!/(T-k)!``.
    """
    rows = []
    for labels in itertools.product(range(num_tracks + 1), repeat=num_detections):
        real = [t for t in labels if t < num_tracks]
        if len(real) == len(set(real)):
            rows.append(labels)
    return np.array(rows, dtype=np.int64).reshape(len(rows), num_detections)


def frame_option_count(num_detections: int, num_tracks: int) -> int:
    """``Σ_k C(D, k) · T!/(T-k)!``: how many rows :func:`frame_options` has, without them."""
    return sum(math.comb(num_detections, k) * math.perm(num_tracks, k)
               for k in range(min(num_detections, num_tracks) + 1))


class FrameAssignments:
    """The feasible set of a :class:`FrameAssignmentMOT` program, frame options crossed.

    Parameters
    ----------
    encode : callable
        Maps a ``(m, N)`` matrix of per-detection labels (all frames) to samples.
    detections_per_frame : sequence of int
    num_tracks : int
    """

    symmetry = 1  # relabelling tracks is a symmetry too, but it is not factored out here

    def __init__(self, encode, detections_per_frame: Sequence[int], num_tracks: int):
        self.encode = encode
        self.detections_per_frame = [int(d) for d in detections_per_frame]
        self.num_tracks = int(num_tracks)

    def count(self) -> int:
        """The number of feasible states, by formula (nothing is enumerated)."""
        return math.prod(frame_option_count(d, self.num_tracks) for d in self.detections_per_frame)

    @property
    def options(self) -> list[np.ndarray]:
        """Every frame's options, built on first use, once per distinct detection count."""
        if not hasattr(self, "_options"):
            table = {d: frame_options(d, self.num_tracks) for d in set(self.detections_per_frame)}
            self._options = [table[d] for d in self.detections_per_frame]
        return self._options

    def chunks(self, chunk_size: int = 1 << 16) -> Iterator[np.ndarray]:
        for picks in product_chunks([len(o) for o in self.options], chunk_size):
            # encode answers one labelling as one row: a chunk stays a matrix
            yield np.atleast_2d(self.encode(np.hstack([opt[p] for opt, p in zip(self.options, picks)])))
