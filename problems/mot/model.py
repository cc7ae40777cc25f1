"""Frame-assignment multi-object tracking (thesis 6.2, eq. 6.1–6.11)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from qvision.errors import ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.problem import Problem
from qvision.program import BinaryProgram
from qvision.program.builder import ProgramBuilder
from qvision.program.spaces import PartialInjections
from qvision.validate import finite_number, numeric_array, whole_number

from .components import labelling_objective
from .config import (
    DEFAULT_BETA,
    DEFAULT_MAX_GAP,
    MAX_GENERATED_DETECTIONS,
    MAX_GENERATED_FRAMES,
)

__all__ = ["FrameAssignmentMOT", "Tracking", "validate_similarity", "split_interrupted"]


def split_interrupted(labels, frames, max_gap: int) -> np.ndarray:
    """Relabel tracks so that a track interrupted for more than ``max_gap`` frames becomes
    two; tracks are numbered by their first detection. ``-1`` (false positive) stays."""
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames)
    out = np.full(len(labels), -1, dtype=np.int64)
    pieces = []
    for t in np.unique(labels[labels >= 0]):
        dets = np.flatnonzero(labels == t)
        breaks = np.flatnonzero(np.diff(frames[dets]) > max_gap) + 1
        pieces.extend(np.split(dets, breaks))
    pieces.sort(key=lambda piece: piece[0])
    for k, piece in enumerate(pieces):
        out[piece] = k
    return out


@dataclass(frozen=True)
class Tracking:
    """Decoded tracks of one problem.

    Attributes
    ----------
    tracks : list of list of (frame, detection)
        Detections of each track in frame order; ``detection`` is the index within its frame.
        A track id interrupted for longer than ``max_gap`` frames is split into two tracks.
    false_positives : list of (frame, detection)
        Detections on the dummy track.
    labels : (N,) int array
        Track of every detection (global order, frame by frame); ``-1`` for a false positive.
    """

    tracks: list[list[tuple[int, int]]]
    false_positives: list[tuple[int, int]]
    labels: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"tracks": [[list(p) for p in t] for t in self.tracks],
                "false_positives": [list(p) for p in self.false_positives],
                "labels": self.labels.tolist()}


def _counts(detections_per_frame) -> np.ndarray:
    counts = np.asarray(detections_per_frame)
    if counts.ndim != 1 or counts.size == 0:
        raise ValidationError("detections_per_frame", "must be a non-empty sequence of counts",
                              "give the number of detections in each frame")
    if not np.issubdtype(counts.dtype, np.number) or np.any(counts < 0) or np.any(
            counts != np.round(counts)):
        raise ValidationError("detections_per_frame", "holds a value that is not a "
                              "non-negative integer", "count detections with whole numbers")
    return counts.astype(np.int64)


def validate_similarity(similarity, frame_of: np.ndarray, *, allow_any_scores: bool = False):
    """Similarity as ``(a, b, s)`` arrays with ``a < b`` in different frames, or an error.

    Accepts an ``(N, N)`` sparse or dense matrix (symmetric, or one triangle) or an
    ``(m, 3)`` array of ``(a, b, score)`` rows over global detection indices. A dense array
    of shape ``(N, N)`` is always read as a matrix.
    """
    n = len(frame_of)
    if sp.issparse(similarity) or np.shape(similarity) == (n, n):
        matrix = sp.coo_matrix(similarity, dtype=np.float64)
        if matrix.shape != (n, n):
            raise ValidationError("similarity", f"has shape {matrix.shape}, expected ({n}, {n})",
                                  "index rows and columns by global detection number")
        rows, cols, scores = matrix.row, matrix.col, matrix.data
    else:
        triples = numeric_array(similarity, "similarity", "give an (N, N) matrix or (a, b, score) rows")
        triples = triples.reshape(-1, 3) if triples.size else np.zeros((0, 3))
        if triples.size and np.size(similarity) % 3:
            raise ValidationError("similarity", f"has {np.size(similarity)} values, not rows of 3",
                                  "give an (N, N) matrix or (a, b, score) rows")
        if not np.all(np.isfinite(triples[:, :2])) or np.any(triples[:, :2] != np.round(triples[:, :2])):
            raise ValidationError("similarity", "has non-integer detection indices",
                                  "give rows (a, b, score) with integer a and b")
        rows, cols, scores = triples[:, 0].astype(np.int64), triples[:, 1].astype(np.int64), triples[:, 2]
    if len(rows) and (rows.min() < 0 or cols.min() < 0 or max(rows.max(), cols.max()) >= n):
        raise ValidationError("similarity", f"names a detection outside 0..{n - 1}",
                              "index detections globally, frame by frame")
    if not np.all(np.isfinite(scores)):
        raise ValidationError("similarity", "contains NaN or infinite scores",
                              "drop those pairs or give finite scores")
    if not allow_any_scores and len(scores) and (scores.min() < -1 or scores.max() > 1):
        raise ValidationError("similarity", "has scores outside [-1, 1]",
                              "rescale them, or pass allow_any_scores=True")
    same = frame_of[rows] == frame_of[cols]
    if np.any(same & (rows != cols)):
        raise ValidationError("similarity", "pairs two detections of the same frame",
                              "only detections of different frames can share a track")
    keep = rows != cols
    a, b, s = np.minimum(rows, cols)[keep], np.maximum(rows, cols)[keep], scores[keep]
    # A pair given in both orders (a symmetric matrix) must agree; it counts once.
    key = a.astype(np.int64) * n + b
    order = np.argsort(key, kind="stable")
    key, s = key[order], s[order]
    unique, start = np.unique(key, return_index=True)
    group = np.repeat(np.arange(len(unique)), np.diff(np.r_[start, len(key)]))
    if len(s) and np.abs(s - s[start][group]).max() > 1e-9:
        raise ValidationError("similarity", "gives one pair two different scores",
                              "make the matrix symmetric or give each pair once")
    a, b, s = unique // n, unique % n, s[start]
    return a.astype(np.int64), b.astype(np.int64), s.astype(np.float64)




class FrameAssignmentMOT(Problem):
    """Assign detections to tracks frame by frame (thesis 6.2).

    Frame ``f`` has ``D_f`` real detections plus a dummy detection; there are ``T`` real
    tracks plus a dummy track. Variable ``(f, d, t)`` puts detection ``d`` of frame ``f`` on
    track ``t`` (``d = D_f``: the dummy detection, the track is inactive; ``t = T``: the
    dummy track, a false positive). The pair (dummy detection, dummy track) carries no
    meaning and has no variable.

    Constraints (named rows): ``track[f,t]`` — every real track receives exactly one
    detection, real or dummy, in every frame (6.1); ``det[f,d]`` — every real detection goes
    to exactly one track, real or dummy (6.2).

    Objective (6.3–6.6): for every ordered frame pair ``0 < |i − j| <= max_gap`` and real
    track ``t``, ``q = −similarity`` for each pair of detections ``t`` holds in frames ``i``
    and ``j`` — both blocks ``Q_ij`` and ``Q_ji``, so each unordered pair counts twice — plus
    ``beta`` per false positive.

    Parameters
    ----------
    detections_per_frame : sequence of int
    similarity : sparse matrix, dense matrix or (m, 3) array
        Scores of detection pairs (global indices, frame by frame), see
        :func:`validate_similarity`. Pairs more than ``max_gap`` frames apart are ignored.
    num_tracks : int
        ``T``, the number of real tracks.
    max_gap : int
        ``Δf_max``.
    beta : float
        Objective added per false positive. The thesis' small negative value makes leaving a
        weak detection unassigned slightly rewarding.
    allow_any_scores : bool
        Accept scores outside ``[-1, 1]``.
    warm_start : (N,) int array, optional
        Track labels from another method (``-1``: false positive), given to MIQP solvers as
        a MIP start (:attr:`BinaryProgram.warm_start`); see ``tracking.window_slots``.
    """

    kind = "frame-assignment-mot"

    def __init__(self, detections_per_frame, similarity, num_tracks: int, *, max_gap: int = DEFAULT_MAX_GAP,
                 beta: float = DEFAULT_BETA, allow_any_scores: bool = False, warm_start=None):
        self.counts = _counts(detections_per_frame)
        self.num_tracks = whole_number(num_tracks, "num_tracks", "use at least one real track", low=1)
        self.max_gap = whole_number(max_gap, "max_gap", "use a frame gap of at least 1", low=1)
        self.beta = finite_number(beta, "beta", "use a small negative number")
        self.allow_any_scores = bool(allow_any_scores)
        self.frame_of = np.repeat(np.arange(len(self.counts)), self.counts)
        self.first = np.concatenate([[0], np.cumsum(self.counts)[:-1]])  # global index offset
        self.pair_a, self.pair_b, self.pair_score = validate_similarity(
            similarity, self.frame_of, allow_any_scores=allow_any_scores)
        self._layout()
        self.warm_start, self._warm_sample = None, None
        if warm_start is not None:
            warm_start = np.asarray(warm_start, dtype=np.int64)
            if warm_start.shape != (self.num_detections,) or warm_start.max(initial=-1) >= self.num_tracks:
                raise ValidationError("warm_start", f"has shape {warm_start.shape} or a label >= {self.num_tracks}",
                                      f"give one label in -1..{self.num_tracks - 1} per detection")
            self._warm_sample = self.encode(warm_start)  # refuses a track used twice in a frame
            self.warm_start = warm_start

    # ------------------------------------------------------------------ variables
    def _layout(self) -> None:
        """Index arithmetic of the variables: frame blocks of (D_f + 1)(T + 1) − 1."""
        t1 = self.num_tracks + 1
        block = (self.counts + 1) * t1 - 1
        self.block_start = np.concatenate([[0], np.cumsum(block)[:-1]])
        self.num_variables = int(block.sum())
        frame = np.repeat(np.arange(len(self.counts)), block)
        local = np.arange(self.num_variables) - self.block_start[frame]
        self.var_frame, self.var_det, self.var_track = frame, local // t1, local % t1

    def size_estimate(self) -> ProblemSize:
        """Variables from the layout; couplings from the scored pairs (each pair couples it
        on every real track) and the per-frame rows; feasible states by formula."""
        t1 = self.num_tracks + 1
        rows = int(((self.counts + 1) * t1 * (self.counts + t1)).sum()) // 2
        return ProblemSize(self.num_variables, 2 * len(self.pair_a) * self.num_tracks + rows,
                           PartialInjections.count_for(self.counts, self.num_tracks),
                           items=int(self.counts.sum()))

    def variable(self, frame, det, track) -> np.ndarray:
        """Column of ``(frame, det, track)`` (vectorised)."""
        return self.block_start[frame] + np.asarray(det) * (self.num_tracks + 1) + track

    @property
    def num_frames(self) -> int:
        return len(self.counts)

    @property
    def num_detections(self) -> int:
        return int(self.counts.sum())

    # ------------------------------------------------------------------ compile
    def pairs_in_gap(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(a, b, s)`` of the scored pairs at most ``max_gap`` frames apart."""
        used = np.abs(self.frame_of[self.pair_b] - self.frame_of[self.pair_a]) <= self.max_gap
        return self.pair_a[used], self.pair_b[used], self.pair_score[used]

    def _track_couplings(self) -> sp.csr_matrix:
        """The objective's couplings: ``−2s`` between the variables putting a pair's two
        detections on the same real track, for every real track (in either layout)."""
        a, b, s = self.pairs_in_gap()
        tracks = np.arange(self.num_tracks)
        rows = self.variable(self.frame_of[a][:, None], (a - self.first[self.frame_of[a]])[:, None], tracks)
        cols = self.variable(self.frame_of[b][:, None], (b - self.first[self.frame_of[b]])[:, None], tracks)
        weights = np.repeat(-2.0 * s, self.num_tracks)  # q = −similarity in both Q_ij and Q_ji
        return sp.csr_matrix((weights, (rows.ravel(), cols.ravel())), shape=(self.num_variables,) * 2)

    def compile(self) -> BinaryProgram:
        n, T = self.num_variables, self.num_tracks
        quadratic = self._track_couplings()

        real_det = self.var_det < self.counts[self.var_frame]
        linear = np.where(real_det & (self.var_track == T), self.beta, 0.0)

        columns = np.arange(n)
        real_track = self.var_track < T
        track_row = np.cumsum(np.r_[0, np.full(self.num_frames, T)])[self.var_frame] + self.var_track
        det_row = self.first[self.var_frame] + self.var_det
        num_track_rows = self.num_frames * T
        g_track = sp.csr_matrix((np.ones(real_track.sum()), (track_row[real_track], columns[real_track])),
                                shape=(num_track_rows, n))
        g_det = sp.csr_matrix((np.ones(real_det.sum()), (det_row[real_det], columns[real_det])),
                              shape=(self.num_detections, n))
        labels = list(zip(self.var_frame.tolist(), self.var_det.tolist(), self.var_track.tolist()))
        return (ProgramBuilder(labels)
                .objective(quadratic, linear)
                .equal(g_track, 1, names=[f"track[{f},{t}]" for f in range(self.num_frames) for t in range(T)])
                .equal(g_det, 1, names=[f"det[{f},{d}]" for f in range(self.num_frames)
                                        for d in range(self.counts[f])])
                .enumerable(self._feasible_space())
                .hints(feasible_point=self.encode(np.full(self.num_detections, -1)), warm_start=self._warm_sample,
                       multiplier_bound=self._multiplier_bound(quadratic))
                .build())

    def _feasible_space(self) -> PartialInjections:
        """Per frame, detections on distinct tracks or marked false (their own variable);
        a track without a detection holds the frame's dummy detection."""
        T = self.num_tracks
        local = np.arange(self.num_detections) - self.first[self.frame_of]
        items = self.variable(self.frame_of[:, None], local[:, None], np.arange(T + 1)[None, :])
        frames = np.arange(self.num_frames)[:, None]
        vacant = self.variable(frames, self.counts[:, None], np.arange(T)[None, :])
        return PartialInjections(self.counts, T, items, vacant)

    def _multiplier_bound(self, quadratic: sp.csr_matrix) -> float:
        """``λ* = max(max_v Σ_u max(0, −w_uv) + max(β, 0), |β|)``.

        Any ``λ > λ*`` makes the feasible optimum the ground state. Every infeasible state
        has a move towards feasibility that lowers the penalty by at least ``λ``: drop a
        surplus dummy detection (no objective change); give an empty track its dummy
        detection; turn a surplus real assignment into a false positive or hand its track
        the dummy detection (losing at most the attractions ``Σ_u max(0, −w_uv)`` of that
        variable, plus ``β`` if positive); drop a surplus false positive (``−β``); or mark an
        unassigned detection a false positive (``β``). Tested by brute force.
        """
        attraction = -quadratic.minimum(0)
        per_variable = np.asarray(attraction.sum(axis=0)).ravel() + np.asarray(
            attraction.sum(axis=1)).ravel()
        return max(float(per_variable.max(initial=0.0)) + max(self.beta, 0.0), abs(self.beta))

    # ------------------------------------------------------------------ samples and answers
    def feasible_chains(self, reads: int, rng):
        """Per-frame partial-injection chains (:class:`~.moves.InjectionChains`)."""
        from .moves import InjectionChains

        return InjectionChains(self, reads, rng)

    def encode(self, labels) -> np.ndarray:
        """Samples from per-detection track labels (``-1`` or ``T``: false positive).

        ``labels`` is ``(N,)`` or ``(m, N)``; a label repeated within a frame is an error.
        """
        labels = np.atleast_2d(np.asarray(labels, dtype=np.int64))
        T = self.num_tracks
        labels = np.where(labels < 0, T, labels)
        m = len(labels)
        z = np.zeros((m, self.num_variables), dtype=np.uint8)
        if self.num_detections:
            frames = self.frame_of
            local = np.arange(self.num_detections) - self.first[frames]
            z[np.arange(m)[:, None], self.variable(frames, local, labels)] = 1
        # Tracks with no detection in a frame hold that frame's dummy detection.
        active = np.zeros((m, self.num_frames, T), dtype=bool)
        rows, dets = np.nonzero(labels < T)
        self._refuse_shared_tracks(rows, dets, labels[rows, dets])
        active[rows, self.frame_of[dets], labels[rows, dets]] = True
        rows, frames, tracks = np.nonzero(~active)
        z[rows, self.variable(frames, self.counts[frames], tracks)] = 1
        return z[0] if m == 1 else z

    def _refuse_shared_tracks(self, rows, dets, tracks) -> None:
        """Raise if a labelling (row of a label matrix) puts two detections of one frame on
        one real track; ``rows, dets, tracks`` are its real assignments."""
        slots = (np.asarray(rows) * self.num_frames + self.frame_of[dets]) * self.num_tracks + tracks
        if len(np.unique(slots)) < len(slots):
            raise ValidationError("labels", "give one track two detections in a frame",
                                  "use each real track at most once per frame")

    def decode(self, sample) -> Tracking:
        z = np.asarray(sample).reshape(-1)
        T = self.num_tracks
        on = np.flatnonzero(z)
        real = (self.var_det[on] < self.counts[self.var_frame[on]])
        on = on[real]
        labels = np.full(self.num_detections, -1, dtype=np.int64)
        global_det = self.first[self.var_frame[on]] + self.var_det[on]
        tracks = self.var_track[on]
        # An infeasible sample may put a detection on several tracks: the first one wins.
        order = np.argsort(global_det, kind="stable")
        first = np.unique(global_det[order], return_index=True)[1]
        chosen = order[first]
        labels[global_det[chosen]] = np.where(tracks[chosen] < T, tracks[chosen], -1)
        return self.tracking_from_labels(labels)

    def tracking_from_labels(self, labels) -> Tracking:
        """Group per-detection labels into tracks, splitting gaps longer than ``max_gap``."""
        final = split_interrupted(labels, self.frame_of, self.max_gap)
        local = np.arange(self.num_detections) - self.first[self.frame_of]
        tracks = [[(int(self.frame_of[d]), int(local[d])) for d in np.flatnonzero(final == k)]
                  for k in range(int(final.max(initial=-1)) + 1)]
        fps = [(int(self.frame_of[d]), int(local[d])) for d in np.flatnonzero(final < 0)]
        return Tracking(tracks, fps, final)

    def objective_of(self, tracking: Tracking) -> float:
        """Eq. 6.3–6.6 plus ``β`` per false positive of ``tracking``, from its labels by the
        family's one formula (:func:`~.components.labelling_objective`), no program built."""
        pairs = np.column_stack([self.pair_a, self.pair_b, self.pair_score])
        return labelling_objective(tracking.labels, self.frame_of, pairs, self.beta, self.max_gap)

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        return {"detections_per_frame": self.counts.tolist(),
                "similarity": np.column_stack([self.pair_a, self.pair_b, self.pair_score]).tolist(),
                "num_tracks": self.num_tracks, "max_gap": self.max_gap, "beta": self.beta,
                "allow_any_scores": self.allow_any_scores}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "FrameAssignmentMOT":
        missing = {"detections_per_frame", "similarity", "num_tracks"} - set(data)
        if missing:
            raise ValidationError("data", f"lacks {sorted(missing)}",
                                  "a frame-assignment-mot problem needs detections_per_frame, "
                                  "similarity and num_tracks")
        return cls(data["detections_per_frame"], np.asarray(data["similarity"]).reshape(-1, 3),
                   data["num_tracks"], max_gap=data.get("max_gap", DEFAULT_MAX_GAP),
                   beta=data.get("beta", DEFAULT_BETA),
                   allow_any_scores=data.get("allow_any_scores", False))

    @classmethod
    def generate(cls, *, frames: int = 5, detections: int = 3, tracks: int | None = None,
                 max_gap: int = DEFAULT_MAX_GAP, sigma: float = 0.2, seed: int | None = None) -> "FrameAssignmentMOT":
        """A synthetic scenario of thesis 6.4.1 (see :func:`synthetic_scenario`)."""
        from .synthetic import synthetic_scenario

        whole_number(frames, "frames", f"generate 1 to {MAX_GENERATED_FRAMES:,} frames", low=1,
                     high=MAX_GENERATED_FRAMES)
        whole_number(detections, "detections", f"generate 1 to {MAX_GENERATED_DETECTIONS:,} detections "
                     "per frame", low=1, high=MAX_GENERATED_DETECTIONS)
        return synthetic_scenario(frames, detections, sigma=sigma, max_gap=max_gap,
                                  num_tracks=tracks, seed=seed).problem

    def __repr__(self) -> str:
        return (f"FrameAssignmentMOT({self.num_frames} frames, {self.num_detections} detections, "
                f"{self.num_tracks} tracks, max_gap={self.max_gap})")
