"""Matching the tracks of two overlapping windows (thesis 6.3.2, eq. 6.21)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from qvision.boxes import min_cost_assignment
from qvision.errors import ValidationError
from qvision.plugins_api.problem import Problem
from qvision.program import BinaryProgram
from qvision.program.builder import ProgramBuilder

__all__ = ["TrackStitching", "Matching", "stitch"]


@dataclass(frozen=True)
class Matching:
    """Which track of the later window continues which track of the earlier one."""

    pairs: dict[int, int]  # later-window track -> earlier-window track

    def to_dict(self) -> dict[str, Any]:
        return {"pairs": {str(k): v for k, v in self.pairs.items()}}


class TrackStitching(Problem):
    """Eq. 6.21: match tracks ``i`` (earlier window) and ``j`` (later window) to maximise the
    detections they share in the overlap, ``Σ x_ij m_ij`` with ``Σ_i x_ij <= 1`` and
    ``Σ_j x_ij <= 1``; ``m_ij`` is the number of shared detections, or ``no_overlap`` (a
    small negative value) where they share none.

    Parameters
    ----------
    earlier, later : (S,) int arrays
        Track of each shared detection in the earlier and the later window (``-1``: none).
        Only tracks holding at least one shared detection take part.
    no_overlap : float
    """

    kind = "track-stitching"

    def __init__(self, earlier, later, *, no_overlap: float = -0.01):
        self.earlier = np.asarray(earlier, dtype=np.int64).reshape(-1)
        self.later = np.asarray(later, dtype=np.int64).reshape(-1)
        if self.earlier.shape != self.later.shape:
            raise ValidationError("earlier/later", f"have {len(self.earlier)} and "
                                  f"{len(self.later)} entries", "label the same shared detections")
        if not no_overlap < 0:
            raise ValidationError("no_overlap", f"is {no_overlap}", "use a small negative value")
        self.no_overlap = float(no_overlap)
        self.tracks_a = np.unique(self.earlier[self.earlier >= 0])
        self.tracks_b = np.unique(self.later[self.later >= 0])
        both = (self.earlier >= 0) & (self.later >= 0)
        shared = np.zeros((len(self.tracks_a), len(self.tracks_b)))
        np.add.at(shared, (np.searchsorted(self.tracks_a, self.earlier[both]),
                           np.searchsorted(self.tracks_b, self.later[both])), 1)
        self.shared = np.where(shared > 0, shared, self.no_overlap)

    def match(self) -> Matching:
        """The optimum by :func:`~.assignment.min_cost_assignment` (a linear sum assignment);
        what the ``linear-assignment`` solver returns."""
        return self.decode(self.optimum())

    def optimum(self) -> np.ndarray:
        """The optimal sample: pairs of the assignment that share a detection."""
        z = np.zeros(self.shared.shape, dtype=np.uint8)
        if self.shared.size:
            rows, cols = min_cost_assignment(-self.shared)
            keep = self.shared[rows, cols] > 0
            z[rows[keep], cols[keep]] = 1
        return z.ravel()

    def compile(self) -> BinaryProgram:
        na, nb = self.shared.shape
        labels = [(int(a), int(b)) for a in self.tracks_a for b in self.tracks_b]
        index = np.arange(na * nb).reshape(na, nb)
        # Σ_j x_ij <= 1 and Σ_i x_ij <= 1 are, for binaries, pairwise exclusions.
        first, second = np.triu_indices(nb, 1)
        pairs = [np.column_stack([index[:, first].ravel(), index[:, second].ravel()])]
        first, second = np.triu_indices(na, 1)
        pairs.append(np.column_stack([index[first].ravel(), index[second].ravel()]))
        return ProgramBuilder(labels).objective(linear=-self.shared.ravel()).exclude(np.vstack(pairs)).build()

    def decode(self, sample) -> Matching:
        z = np.asarray(sample).reshape(self.shared.shape)
        rows, cols = np.nonzero(z)
        return Matching({int(self.tracks_b[c]): int(self.tracks_a[r]) for r, c in zip(rows, cols)
                         if self.shared[r, c] > 0})

    def to_dict(self) -> dict[str, Any]:
        return {"earlier": self.earlier.tolist(), "later": self.later.tolist(),
                "no_overlap": self.no_overlap}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrackStitching":
        return cls(data["earlier"], data["later"], no_overlap=data.get("no_overlap", -0.01))


def stitch(earlier, later) -> dict[int, int]:
    """Later-window track -> earlier-window track: the :class:`TrackStitching` of the shared
    detections, solved through :func:`qvision.solve` by ``linear-assignment``."""
    import qvision

    return qvision.solve(TrackStitching(earlier, later), solver="linear-assignment").best.pairs
