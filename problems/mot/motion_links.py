"""Joining tracks across gaps longer than ``Δf_max`` by the motion tracker's identities.

The frame-assignment problem links detections at most ``Δf_max`` frames apart, so a person
missed for longer comes out as two tracks. The motion tracker (:mod:`.motion`) predicts a
box through such a gap; where it follows two consecutive tracks as one object, they are
joined.
"""

from __future__ import annotations

import numpy as np

from .kinematics import renumber_by_first_detection, track_spans

__all__ = ["link_tracks"]


def link_tracks(labels, frames, reference, max_age: int, min_gap: int = 0) -> np.ndarray:
    """``labels`` with tracks joined where ``reference`` sees one object.

    Each track takes the reference id most of its detections carry. Tracks with the same
    reference id are joined in frame order when the later one starts after the earlier
    one ends, more than ``min_gap`` and at most ``max_age`` frames later (``min_gap =
    Δf_max`` leaves the pairs the problem itself could link as it decided); tracks that
    overlap in time stay apart.
    Tracks are renumbered by first detection; ``-1`` stays.
    """
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    reference = np.asarray(reference, dtype=np.int64)
    tracked = np.flatnonzero((labels >= 0) & (reference >= 0))
    ids = np.unique(labels[labels >= 0])
    if not len(ids):
        return labels.copy()
    track = np.searchsorted(ids, labels)
    # the reference id carried most often by each track (ties: the smaller id)
    pairs, counts = np.unique(np.column_stack([track[tracked], reference[tracked]]), axis=0,
                              return_counts=True)
    order = np.lexsort((pairs[:, 1], -counts, pairs[:, 0]))
    first_row = order[np.r_[True, np.diff(pairs[order, 0]) != 0]]
    dominant = np.full(len(ids), -1, dtype=np.int64)
    dominant[pairs[first_row, 0]] = pairs[first_row, 1]
    on = labels >= 0
    _, start, end = track_spans(labels, frames)
    joined = np.arange(len(ids))
    chain_end: dict[int, tuple[int, int]] = {}  # reference id -> (chain head, last frame)
    for k in np.lexsort((ids, start)):  # one step per track
        ref = int(dominant[k])
        if ref >= 0 and ref in chain_end:
            head, last = chain_end[ref]
            if last + min_gap < start[k] <= last + max_age:
                joined[k] = head
                chain_end[ref] = (head, int(end[k]))
                continue
        if ref >= 0:
            chain_end[ref] = (k, int(end[k]))
    out = np.full(len(labels), -1, dtype=np.int64)
    out[on] = joined[track[on]]
    return renumber_by_first_detection(out)




