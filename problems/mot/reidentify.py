"""Re-identifying track fragments by motion: one person missed for a long stretch keeps one id.

A person the detector loses for longer than the problem's ``Δf_max`` (an occlusion, a run
of misses) leaves two tracks. Each track's motion at its ends — a constant-velocity line
fitted to its last (first) detections — predicts where it should reappear (have come
from); a later track that starts where the earlier one's motion leads, and whose own motion
leads back, is its continuation. Ends and starts are matched one to one by a linear sum
assignment on the prediction error over a tolerance that widens with the gap, so chains of
fragments join and no track gets two successors.
"""

from __future__ import annotations

import numpy as np

from qvision.boxes import min_cost_assignment

from .config import DEFAULT_HORIZON
from .kinematics import (
    BASE_TOLERANCE,
    MAX_SIZE_CHANGE,
    MIN_SIZE,
    TOLERANCE_PER_FRAME,
    end_motion,
    renumber_by_first_detection,
    two_way_errors,
)
from .motion import to_cxcywh

__all__ = ["reconnect_fragments", "fragment_links", "at_edge_moving_out", "DECIDED_GAP"]
# Gaps of up to this many frames are left as the problem and the hop cuts decided them. (measured:
# docs/guide/defaults.md)
DECIDED_GAP = 1
# A box within this share of the frame's size of its edge is at the edge: a fragment that
# ends there moving out has left the scene, one that starts there moving in has entered it.
EDGE = 0.02






def at_edge_moving_out(boxes: np.ndarray, velocity: np.ndarray, known: np.ndarray,
                       extent: np.ndarray) -> np.ndarray:
    """Whether each box touches the frame's edge (``extent``: left, top, right, bottom of
    all detections) while its centre moves ``velocity`` (per frame) out through that edge."""
    left, top, right, bottom = extent
    margin = EDGE * np.array([right - left, bottom - top])
    x0, y0 = boxes[:, 0], boxes[:, 1]
    x1, y1 = x0 + boxes[:, 2], y0 + boxes[:, 3]
    out = (((x0 <= left + margin[0]) & (velocity[:, 0] < 0)) | ((x1 >= right - margin[0]) & (velocity[:, 0] > 0))
           | ((y0 <= top + margin[1]) & (velocity[:, 1] < 0)) | ((y1 >= bottom - margin[1]) & (velocity[:, 1] > 0)))
    return out & known


def fragment_links(labels, frames, boxes, *, min_gap: int = 0, horizon: int = DEFAULT_HORIZON,
                   untrimmed=None):
    """Every (earlier, later) pair of tracks that could be one person's: ``ids`` of the
    tracks and ``(T, T)`` arrays of the motion's prediction error in box heights (the mean
    larger of the two directions where both fragments have a velocity), the log size change, the gap
    in frames, how many of the two have a velocity (0–2), and whether the pair is a
    candidate at all (gap in ``(min_gap, horizon]``, or in ``(0, horizon]`` where the
    earlier one's end or the later one's start was cut off (``untrimmed``, see
    :func:`reconnect_fragments`); the earlier one not ending at the
    frame's edge moving out, the later one not starting there moving in). ``None``
    without two tracks."""
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    state = to_cxcywh(np.asarray(boxes, dtype=float))
    ids = np.unique(labels[labels >= 0])
    if len(ids) < 2:
        return None
    order = np.lexsort((frames, labels))
    order = order[labels[order] >= 0]
    bounds = np.searchsorted(labels[order], ids)
    members = np.split(order, bounds[1:])
    start = np.array([frames[m[0]] for m in members])
    end = np.array([frames[m[-1]] for m in members])
    tail = [end_motion(state, frames, m) for m in members]             # forward from the end
    head = [end_motion(state, -frames, m[::-1]) for m in members]      # backward from the start
    tail_pos, tail_vel, tail_known = (np.array(v) for v in zip(*tail))
    head_pos, head_vel, head_known = (np.array(v) for v in zip(*head))
    gap = start[None, :] - end[:, None]                                  # (earlier i, later j)
    opened_end, opened_start = _cut_ends(labels, untrimmed, frames, ids, start, end)
    shortest = np.where(opened_end[:, None] | opened_start[None, :], 0, min_gap)
    candidate = (gap > shortest) & (gap <= horizon)
    # who walked out of the frame is gone, and who walked in is someone new
    boxes = np.asarray(boxes, dtype=float)
    extent = np.r_[boxes[:, :2].min(0), (boxes[:, :2] + boxes[:, 2:]).max(0)]
    left = at_edge_moving_out(boxes[[m[-1] for m in members]], tail_vel, tail_known, extent)
    entered = at_edge_moving_out(boxes[[m[0] for m in members]], head_vel, head_known, extent)
    candidate &= ~left[:, None] & ~entered[None, :]
    height = (tail_pos[:, None, 2] + head_pos[None, :, 2]) / 2
    # i's motion carried forward to j's start; j's carried back to i's end
    err_forward, err_backward = two_way_errors(tail_pos[:, None], tail_vel[:, None],
                                               head_pos[None, :], head_vel[None, :], gap)
    known = tail_known[:, None].astype(float) + head_known[None, :]
    both = np.maximum(err_forward, err_backward)  # both motions must agree (the mean joined more wrongly)
    one = np.where(tail_known[:, None], err_forward, err_backward)
    error = np.where(known == 2, both, np.where(known == 1, one, np.minimum(err_forward, err_backward)))
    error = error / np.maximum(height, 1e-6)
    size_change = np.abs(np.log(np.maximum(head_pos[None, :, 2], 1e-6) / np.maximum(tail_pos[:, None, 2], 1e-6)))
    return ids, error, size_change, gap, known, candidate


def _cut_ends(labels, untrimmed, frames, ids, start, end) -> tuple[np.ndarray, np.ndarray]:
    """Whether each track (``ids``, spanning ``start``-``end`` in ``labels``) had rows cut
    off after its end, and before its start: rows it held in ``untrimmed`` that ``labels``
    leaves unassigned."""
    if untrimmed is None:
        return np.zeros(len(ids), dtype=bool), np.zeros(len(ids), dtype=bool)
    untrimmed = np.asarray(untrimmed, dtype=np.int64)
    cut = np.flatnonzero((labels < 0) & np.isin(untrimmed, ids))
    track = np.searchsorted(ids, untrimmed[cut])
    after = np.bincount(track, frames[cut] > end[track], len(ids)) > 0
    before = np.bincount(track, frames[cut] < start[track], len(ids)) > 0
    return after, before


def reconnect_fragments(labels, frames, boxes, *, min_gap: int = 0,
                        horizon: int = DEFAULT_HORIZON, tolerance: float = 1.0,
                        untrimmed=None) -> np.ndarray:
    """``labels`` with fragments of one person's track joined across gaps of more than
    ``min_gap`` and at most ``horizon`` frames.

    Parameters
    ----------
    labels : (N,) int array
        Track of every detection, ``-1`` for none.
    frames : (N,) int array
    boxes : (N, 4) array of (left, top, width, height)
    min_gap : int
        Gaps up to this many frames are left as they are (``Δf_max``: the problem decided them).
    horizon : int
        Longest gap bridged.
    tolerance : float
        Scale of the accepted prediction error (1: :data:`BASE_TOLERANCE` box heights plus
        :data:`TOLERANCE_PER_FRAME` per frame of gap).
    untrimmed : (N,) int array, optional
        ``labels`` before :func:`~.double_boxes.trim_shadow_ends` cut tracks' double ends
        (rows it held there and ``labels`` leaves at ``-1`` were cut). A track whose end
        (start) was cut may join a later (an earlier) one
        across any gap, however short: the cut made that gap, so the problem never decided it
        (a person's track ending on a double box in the frame where a new track takes them on).

    Returns
    -------
    (N,) int array
        Tracks renumbered ``0..`` by first detection; ``-1`` stays.

    Examples
    --------
    One walker seen in frames 0–9 and 30–39 and nothing between: one track again.

    >>> frames = np.r_[0:10, 30:40]
    >>> boxes = np.column_stack([10.0 + 4 * frames, np.full(20, 50.0), np.full(20, 20.0), np.full(20, 60.0)])
    >>> reconnect_fragments(np.r_[np.zeros(10, int), np.ones(10, int)], frames, boxes).tolist() == [0] * 20
    True
    """
    labels = np.asarray(labels, dtype=np.int64)
    links = fragment_links(labels, frames, boxes, min_gap=min_gap, horizon=horizon, untrimmed=untrimmed)
    if links is None:
        return renumber_by_first_detection(labels)
    ids, error, size_change, gap, known, candidate = links
    allowed = tolerance * (BASE_TOLERANCE + TOLERANCE_PER_FRAME * gap) * np.where(known > 0, 1.0, 0.5)
    cost = error / np.maximum(allowed, 1e-9) + size_change / MAX_SIZE_CHANGE
    sizes = np.bincount(np.searchsorted(ids, labels[labels >= 0]), minlength=len(ids))
    good = (candidate & (error < allowed) & (size_change < MAX_SIZE_CHANGE)
            & (sizes[:, None] >= MIN_SIZE) & (sizes[None, :] >= MIN_SIZE))
    if not good.any():
        return renumber_by_first_detection(labels)
    on = labels >= 0
    big = 1e6
    rows, cols = min_cost_assignment(np.where(good, cost, big))
    keep = good[rows, cols]
    successor = np.full(len(ids), -1)
    successor[rows[keep]] = cols[keep]
    has_predecessor = np.zeros(len(ids), dtype=bool)
    has_predecessor[cols[keep]] = True
    chain = np.arange(len(ids))
    for first in np.flatnonzero(~has_predecessor):  # one step per chain link
        k = first
        while successor[k] >= 0:
            k = successor[k]
            chain[k] = first
    out = labels.copy()
    out[on] = chain[np.searchsorted(ids, labels[on])]
    return renumber_by_first_detection(out)

