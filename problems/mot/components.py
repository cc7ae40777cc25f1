"""Independent parts of a frame-assignment problem: sets of detections no track must cross.

The objective (eq. 6.3–6.6) only couples detections that share a track. Take any labelling
and cut each track where it passes from one set of detections joined by attracting pairs
(score > 0, at most ``Δf_max`` frames apart) to another: the attracting pairs are all kept,
and the pairs cut are repelling or unscored, whose terms are ``≥ 0``. The cut labelling is
never worse, so with enough tracks the optimum of the whole is the union of the optima of
those sets, each a problem of its own with a few tracks — far smaller, and free of the
symmetry between the window's many interchangeable tracks that makes MIQP solvers slow.

A part's warm start is often optimal already; :func:`objective_lower_bound` proves it when
:func:`labelling_objective` of the start meets it, and then no solver runs.

The same cut inside one track (:func:`cut_unattracted`) settles ties: two pieces of a track
that no attracting pair joins score the same on one track as on two, so solvers pick either
at random; cut, the tracks no longer depend on the solver.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["attraction_components", "cut_unattracted", "labelling_objective", "objective_lower_bound"]


def attraction_components(frame_of, similarity, max_gap: int) -> list[np.ndarray]:
    """Detections joined, directly or through others, by attracting pairs.

    Parameters
    ----------
    frame_of : (N,) int array
        Frame of every detection.
    similarity : (m, 3) array of (a, b, score)
        Pair scores over the same detection indices.
    max_gap : int
        ``Δf_max``: pairs further apart have no term and join nothing.

    Returns
    -------
    list of int arrays
        Each component's detections in increasing order, components ordered by their first
        detection; every detection is in exactly one (a detection with no attracting pair is
        a component of its own).
    """
    frame_of = np.asarray(frame_of, dtype=np.int64)
    n = len(frame_of)
    similarity = np.asarray(similarity, dtype=float).reshape(-1, 3)
    a, b = similarity[:, 0].astype(np.int64), similarity[:, 1].astype(np.int64)
    joins = (similarity[:, 2] > 0) & (np.abs(frame_of[a] - frame_of[b]) <= max_gap)
    graph = sp.coo_matrix((np.ones(joins.sum()), (a[joins], b[joins])), shape=(n, n))
    _, component = connected_components(graph, directed=False)
    order = np.argsort(component, kind="stable")
    bounds = np.flatnonzero(np.diff(component[order])) + 1
    parts = np.split(order, bounds) if n else []
    return sorted(parts, key=lambda part: part[0])


def cut_unattracted(labels, frame_of, similarity, max_gap: int) -> np.ndarray:
    """Every track cut into its pieces that attracting pairs join, directly or through
    others of the track (score > 0, at most ``max_gap`` frames apart).

    The pairs cut are repelling or unscored, so the objective never rises, and at an
    optimum it stays: the cut labelling is a canonical one among equally good answers (on
    the development sequences SCIP and neal gave the same tracks on 19 of 20 without it
    and on all 20 with it). Pieces keep no gap over ``max_gap`` (each is joined by pairs at
    most that far apart). Labels are renumbered by first detection; ``-1`` stays.
    """
    labels = np.asarray(labels, dtype=np.int64)
    frame_of = np.asarray(frame_of, dtype=np.int64)
    n = len(labels)
    a, b, s = _terms(frame_of, similarity, max_gap)
    joined = (s > 0) & (labels[a] == labels[b]) & (labels[a] >= 0)
    graph = sp.coo_matrix((np.ones(joined.sum()), (a[joined], b[joined])), shape=(n, n))
    _, piece = connected_components(graph, directed=False)
    tracked = np.flatnonzero(labels >= 0)
    pieces, first = np.unique(piece[tracked], return_index=True)  # first: lowest detection
    rank = np.empty(len(pieces), dtype=np.int64)
    rank[np.argsort(tracked[first], kind="stable")] = np.arange(len(pieces))
    out = np.full(n, -1, dtype=np.int64)
    out[tracked] = rank[np.searchsorted(pieces, piece[tracked])]
    return out


def _terms(frame_of, similarity, max_gap: int):
    frame_of = np.asarray(frame_of, dtype=np.int64)
    similarity = np.asarray(similarity, dtype=float).reshape(-1, 3)
    a, b = similarity[:, 0].astype(np.int64), similarity[:, 1].astype(np.int64)
    near = (np.abs(frame_of[a] - frame_of[b]) <= max_gap) & (a != b)
    return a[near], b[near], similarity[near, 2]


def labelling_objective(labels, frame_of, similarity, beta: float, max_gap: int) -> float:
    """Eq. 6.3–6.6 of per-detection slot labels (``-1``: false positive): ``−2s`` for each
    scored pair within ``max_gap`` frames on the same slot, ``β`` per false positive. Slots
    are :func:`~.window_solve.window_slots`'s: a slot never holds two tracks that close."""
    labels = np.asarray(labels, dtype=np.int64)
    a, b, s = _terms(frame_of, similarity, max_gap)
    same = (labels[a] == labels[b]) & (labels[a] >= 0)
    return float(-2.0 * s[same].sum() + beta * np.count_nonzero(labels < 0))


def objective_lower_bound(frame_of, similarity, beta: float, max_gap: int) -> float:
    """A bound no labelling beats: ``Σ_d min(β, −A_d)``, ``A_d`` the attractions of ``d``.

    Each pair's ``−2s`` is half each detection's; a detection on a track collects at most
    its attracting halves, ``−A_d``, and a false positive collects ``β``. A labelling that
    meets the bound (every attracting pair on one track, no repelling pair, the false
    positives exactly the detections with ``−A_d > β``) is optimal without a search.
    """
    frame_of = np.asarray(frame_of, dtype=np.int64)
    a, b, s = _terms(frame_of, similarity, max_gap)
    attraction = np.bincount(a, weights=np.maximum(s, 0), minlength=len(frame_of))
    attraction += np.bincount(b, weights=np.maximum(s, 0), minlength=len(frame_of))
    return float(np.minimum(beta, -attraction).sum())
