"""Frame-assignment tracking encoded for samplers: one variable per (detection, real track)
and pairwise exclusions, no dummy variables.

The thesis' encoding (:class:`~.model.FrameAssignmentMOT`, eq. 6.1–6.2) makes every
detection and every track an exactly-one row over real and dummy variables. Moving one
detection from a track to another there takes four flips through states that violate
rows, each at a penalty of about ``λ``, so simulated annealing cannot swap identities
along a track. Here a false positive is a detection with no variable on, and an inactive
track a track with none on in that frame; the rows become "at most one", which a penalty
states exactly as pairwise products ``λ_e z_i z_j``. Every labelling has the same
objective in both encodings, but the path between two labellings runs through feasible
states (a detection first becomes a false positive), so the barrier is the attractions a
move gives up, not a penalty. Over the 51 development tracking parts where SCIP needs
longest (TUD-Campus noisy, walkers of 30 people), neal at its defaults ended above SCIP's
optimum on 11 of them in the thesis encoding (35.3 in total) and on none in this one.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from qvision.errors import ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.program import BinaryProgram
from qvision.program.builder import ProgramBuilder
from qvision.program.spaces import PartialInjections

from .config import DEFAULT_MAX_GAP
from .model import FrameAssignmentMOT

__all__ = ["ExclusionFrameAssignmentMOT"]


class ExclusionFrameAssignmentMOT(FrameAssignmentMOT):
    """:class:`~.model.FrameAssignmentMOT` with one variable per (detection, real track).

    Variable ``(f, d, t)`` puts real detection ``d`` of frame ``f`` on real track ``t``;
    there are ``N·T`` of them. Exclusions (named rows): ``det[f,d;t,u]`` — a detection is on
    at most one track; ``track[f,t;d,e]`` — a track holds at most one detection per frame.
    The objective is the thesis' (eq. 6.3–6.6 plus ``β`` per false positive, written as
    ``β·N − β Σ z``), so a labelling has the same objective in both encodings. Takes the
    parameters of :class:`~.model.FrameAssignmentMOT`.

    The per-exclusion multipliers of :meth:`exclusion_multipliers` provably keep the
    feasible optimum the ground state at a fraction of the one provable bound
    (:meth:`BinaryProgram.default_multiplier`); they are the program's row proof, so
    samplers get them both at ``"provable"`` and at ``"auto"``, in one round. (The
    first-order estimate ``"auto"`` starts from elsewhere is near zero here, since at the
    all-false-positive point no move pays: over the 51 development parts neal took 17.7 s
    to climb from it against 3.6 s at these, for the same answers.)
    """

    kind = "frame-assignment-mot-exclusion"
    # The constraint-preserving moves of the thesis layout do not apply to this one.
    feasible_chains = None

    def _layout(self) -> None:
        T = self.num_tracks
        self.num_variables = self.num_detections * T
        detection = np.repeat(np.arange(self.num_detections), T)
        self.var_frame = self.frame_of[detection]
        self.var_det = detection - self.first[self.var_frame]
        self.var_track = np.tile(np.arange(T), self.num_detections)

    def variable(self, frame, det, track) -> np.ndarray:
        """Column of ``(frame, det, track)`` for a real track (vectorised)."""
        return (self.first[frame] + np.asarray(det)) * self.num_tracks + track

    def size_estimate(self) -> ProblemSize:
        T, counts = self.num_tracks, self.counts
        exclusions = int(self.num_detections * T * (T - 1) // 2 + T * (counts * (counts - 1) // 2).sum())
        return ProblemSize(self.num_variables, len(self.pair_a) * T + exclusions,
                           PartialInjections.count_for(counts, T), items=self.num_detections)

    # ------------------------------------------------------------------ compile
    def _exclusion_pairs(self) -> np.ndarray:
        """Pairs of columns that must not both be 1: a detection's tracks, then each frame's
        detections on one track."""
        T = self.num_tracks
        t, u = np.triu_indices(T, 1)
        detections = np.arange(self.num_detections)[:, None] * T
        pairs = [np.column_stack([(detections + t).ravel(), (detections + u).ravel()])]
        tracks = np.arange(T)
        for count in np.unique(self.counts[self.counts > 1]):  # frames of equal size at once
            frames = np.flatnonzero(self.counts == count)
            d, e = np.triu_indices(int(count), 1)
            first = self.first[frames][:, None]
            pairs.append(np.column_stack([((first + d)[:, :, None] * T + tracks).ravel(),
                                          ((first + e)[:, :, None] * T + tracks).ravel()]))
        return np.vstack(pairs).astype(np.int64)

    def _exclusion_names(self, pairs: np.ndarray) -> list[str]:
        """``det[f,d;t,u]`` for a detection's two tracks, ``track[f,t;d,e]`` for a track's
        two detections of one frame, read off the pairs' columns."""
        i, j = pairs[:, 0], pairs[:, 1]
        columns = zip(self.var_frame[i].tolist(), self.var_det[i].tolist(), self.var_det[j].tolist(),
                      self.var_track[i].tolist(), self.var_track[j].tolist())
        return [f"det[{f},{d};{t},{u}]" if d == e else f"track[{f},{t};{d},{e}]"
                for f, d, e, t, u in columns]

    def _release(self) -> np.ndarray:
        """Per detection, the most the objective rises when it leaves its track: its
        attractions ``Σ 2s`` (``s > 0``, within the gap), plus ``β``; at least 0."""
        a, b, s = self.pairs_in_gap()
        weights = 2.0 * np.maximum(s, 0.0)
        attraction = (np.bincount(a, weights, minlength=self.num_detections)
                      + np.bincount(b, weights, minlength=self.num_detections))
        return np.maximum(attraction + self.beta, 0.0)

    def compile(self) -> BinaryProgram:
        n, T = self.num_variables, self.num_tracks
        quadratic = self._track_couplings()
        # Clique rows (a detection's tracks, a frame's detections on one track) tighten a
        # MIQP relaxation; they change nothing for samplers.
        detection_rows = sp.csr_matrix((np.ones(n), (np.repeat(np.arange(self.num_detections), T),
                                                     np.arange(n))), shape=(self.num_detections, n))
        track_rows = sp.csr_matrix((np.ones(n), (self.var_frame * T + self.var_track, np.arange(n))),
                                   shape=(self.num_frames * T, n))
        implied = sp.vstack([detection_rows, track_rows], format="csr")
        labels = list(zip(self.var_frame.tolist(), self.var_det.tolist(), self.var_track.tolist()))
        pairs = self._exclusion_pairs()
        release = self._release()  # the scalar bound and the per-row proof both read it
        return (ProgramBuilder(labels)
                .objective(quadratic, np.full(n, -self.beta), offset=self.beta * self.num_detections)
                .exclude(pairs, names=self._exclusion_names(pairs))
                .implied(implied, 1)
                .enumerable(self._feasible_space())
                .hints(feasible_point=np.zeros(n), warm_start=self._warm_sample,
                       multiplier_bound=float(release.max(initial=0.0)),
                       row_multipliers=self._multipliers_of(pairs, release))
                .build())

    def _feasible_space(self) -> PartialInjections:
        """Per frame, detections on distinct tracks or on none (no variable of its own)."""
        T = self.num_tracks
        items = np.arange(self.num_detections)[:, None] * T + np.arange(T + 1)[None, :]
        items[:, T] = -1
        return PartialInjections(self.counts, T, items)

    def exclusion_multipliers(self) -> np.ndarray:
        """Per exclusion ``(i, j)`` (the compiled program's penalty rows, in order):
        ``min(r_i, r_j)`` plus a margin, ``r`` what the variable's detection gives up by
        leaving its track (:meth:`_release`).

        In every infeasible state some exclusion ``(i, j)`` has both on; turning off the one
        with the smaller ``r`` raises the objective by at most ``r`` and lowers the penalty
        by at least ``λ_ij``, so the energy falls. The ground state is therefore feasible,
        and it is the feasible optimum. Tested by brute force.
        """
        return self._multipliers_of(self._exclusion_pairs(), self._release())

    def _multipliers_of(self, pairs: np.ndarray, release: np.ndarray) -> np.ndarray:
        detections = pairs // self.num_tracks
        return np.minimum(release[detections[:, 0]], release[detections[:, 1]]) * (1 + 1e-6) + 1e-9

    # ------------------------------------------------------------------ samples and answers
    def encode(self, labels) -> np.ndarray:
        """Samples from per-detection track labels (``-1`` or ``T``: false positive);
        ``labels`` is ``(N,)`` or ``(m, N)``. A label repeated within a frame is an error."""
        labels = np.atleast_2d(np.asarray(labels, dtype=np.int64))
        T = self.num_tracks
        if labels.shape[1:] != (self.num_detections,) or labels.size and (labels.min() < -1 or labels.max() > T):
            raise ValidationError("labels", f"have shape {labels.shape} or a label outside -1..{T}",
                                  f"give one label in -1..{T} per detection")
        rows, dets = np.nonzero((labels >= 0) & (labels < T))
        self._refuse_shared_tracks(rows, dets, labels[rows, dets])
        z = np.zeros((len(labels), self.num_variables), dtype=np.uint8)
        z[rows, dets * T + labels[rows, dets]] = 1
        return z[0] if len(labels) == 1 else z

    def decode(self, sample):
        """Tracks of a sample; in an infeasible one a detection on several tracks takes the
        first, and a track held twice in a frame keeps its first detection."""
        T = self.num_tracks
        z = np.asarray(sample).reshape(self.num_detections, T)
        labels = np.where(z.any(axis=1), z.argmax(axis=1), -1)
        held = np.flatnonzero(labels >= 0)
        slot = self.frame_of[held] * T + labels[held]
        first = np.unique(slot, return_index=True)[1]
        repeated = np.setdiff1d(np.arange(len(held)), first)
        labels[held[repeated]] = -1
        return self.tracking_from_labels(labels)

    @classmethod
    def generate(cls, *, frames: int = 5, detections: int = 3, tracks: int | None = None,
                 max_gap: int = DEFAULT_MAX_GAP, sigma: float = 0.2,
                 seed: int | None = None) -> "ExclusionFrameAssignmentMOT":
        """A synthetic scenario of thesis 6.4.1 (:meth:`FrameAssignmentMOT.generate`)."""
        thesis = FrameAssignmentMOT.generate(frames=frames, detections=detections, tracks=tracks,
                                             max_gap=max_gap, sigma=sigma, seed=seed)
        return cls.from_dict(thesis.to_dict())

    def __repr__(self) -> str:
        return "Exclusion" + super().__repr__()
