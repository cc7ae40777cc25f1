"""What the track repairs share: where tracks begin and end, their motion at an end, and
least-squares lines over sliding windows of a track's rows.

The stages after the windows' solve (linking, velocity-jump cuts, re-identification,
hand-backs, crossings, smoothing) read tracks through these, never through each other.
Lines over every window of a track's rows come from one pass of cumulative sums, so no
window is looped over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["track_spans", "renumber_by_first_detection", "end_motion", "two_way_errors", "side_motion",
           "motion_mismatch", "window_sums", "WindowLines", "window_lines", "END_DETECTIONS",
           "BASE_TOLERANCE", "TOLERANCE_PER_FRAME", "MAX_SIZE_CHANGE", "MIN_SIZE", "CONTEXT",
           "ONE_SIDED_MARGIN"]


# Detections at each end a fragment's velocity is fitted on.
END_DETECTIONS = 8


# Tolerance of the prediction, in box heights: a base for the box noise and the spread of an
# unknown walk per frame of gap (people turn, stop, speed up). (measured: docs/guide/defaults.md)
BASE_TOLERANCE = 0.3


TOLERANCE_PER_FRAME = 0.0075


# Largest change of box height (log ratio) across a gap.
MAX_SIZE_CHANGE = 0.3


# Fragments shorter than this are not joined: their motion is unknown, and near-person
# false positives form such fragments.
MIN_SIZE = 3


def end_motion(state: np.ndarray, frames: np.ndarray, rows: np.ndarray,
               last: int = END_DETECTIONS) -> tuple[np.ndarray, np.ndarray, bool]:
    """Position ``(cx, cy, h)`` at the end of ``rows`` (in frame order, ending at the end
    of interest), its velocity per frame by least squares through the ``last`` of them,
    and whether it is known."""
    rows = rows[-last:]
    t = frames[rows].astype(float)
    x = state[rows][:, [0, 1, 3]]
    if len(rows) < 2 or t[-1] == t[0]:
        return x[-1], np.zeros(3), False
    tc = t - t.mean()
    velocity = (tc[:, None] * (x - x.mean(0))).sum(0) / (tc ** 2).sum()
    at_end = x.mean(0) + velocity * (t[-1] - t.mean())
    return at_end, velocity, True


def two_way_errors(tail_pos, tail_vel, head_pos, head_vel, gap):
    """Distances (pixels) between where an earlier piece's end motion leads after ``gap``
    frames and where a later piece starts, and between where the later piece's start
    motion leads back and where the earlier one ends. Positions ``(..., ≥2)`` (cx, cy
    first); ``head_vel`` is per *backward* frame (:func:`end_motion` on reversed time).
    Arrays broadcast, so pairs of many pieces are one call."""
    gap = np.asarray(gap)[..., None]
    forward = tail_pos[..., :2] + tail_vel[..., :2] * gap
    backward = head_pos[..., :2] + head_vel[..., :2] * gap
    return (np.linalg.norm(forward - head_pos[..., :2], axis=-1),
            np.linalg.norm(backward - tail_pos[..., :2], axis=-1))


# Frames on either side of a crossing whose detections, all of them, give its motion: a line
# through a fragment's last 8 boxes is what re-identification can have. (measured:
# docs/guide/defaults.md)
CONTEXT = 3 * END_DETECTIONS


ONE_SIDED_MARGIN = 2.5


def side_motion(state, frames, rows, backward: bool):
    """Position, velocity and ``True`` at the crossing side of ``rows``, by the line
    through all of them (the :data:`CONTEXT` frames on that side; after the crossing the
    velocity is per backward frame), or ``None`` where they give no motion."""
    if not len(rows):
        return None
    if backward:
        frames, rows = -frames, rows[::-1]
    motion = end_motion(state, frames, rows, last=len(rows))
    return motion if motion[2] else None


def motion_mismatch(before, after, gap: int) -> float:
    """Prediction error in box heights between the end of one piece and the start of
    another ``gap`` frames later: the largest of the forward error, the backward error and
    how far the two velocities part over the gap. One person overtaking another overlaps
    them for dozens of frames, where both are near either prediction but only one pairing
    keeps each walker's pace."""
    (p, v, _), (q, w, _) = before, after
    parting = np.linalg.norm(v[:2] + w[:2]) * gap  # w is per backward frame: forward it is -w
    return max(*two_way_errors(p, v, q, w, gap), parting) / max((p[2] + q[2]) / 2, 1e-6)


def renumber_by_first_detection(labels) -> np.ndarray:
    """Tracks numbered ``0..`` in the order of their first detection (``-1`` stays).

    >>> renumber_by_first_detection([5, -1, 2, 5, 9]).tolist()
    [0, -1, 1, 0, 2]
    """
    out = np.asarray(labels, dtype=np.int64).copy()
    on = out >= 0
    if not on.any():
        return out
    ids, first_index, inverse = np.unique(out[on], return_index=True, return_inverse=True)
    rank = np.empty(len(ids), dtype=np.int64)
    rank[np.argsort(first_index)] = np.arange(len(ids))
    out[on] = rank[inverse.reshape(-1)]
    return out


def track_spans(labels, frames) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ids, first, last)``: every track's id and its first and last frame (``-1`` left out).

    >>> [a.tolist() for a in track_spans([3, -1, 3, 5], [1, 2, 7, 4])]
    [[3, 5], [1, 4], [7, 4]]
    """
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    on = labels >= 0
    ids, track = np.unique(labels[on], return_inverse=True)
    first = np.full(len(ids), np.iinfo(np.int64).max)
    last = np.full(len(ids), np.iinfo(np.int64).min)
    np.minimum.at(first, track, frames[on])
    np.maximum.at(last, track, frames[on])
    return ids, first, last


def window_sums(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sums of ``values`` (rows) over ``[lo, hi)`` for every position, by cumulative sums.

    >>> window_sums(np.arange(5.0), np.array([0, 1]), np.array([2, 5])).tolist()
    [1.0, 10.0]
    """
    total = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
    return total[hi] - total[lo]


@dataclass(frozen=True)
class WindowLines:
    """Lines ``x ≈ mean_x + slope · (t − mean_t)`` fitted on every window."""

    slope: np.ndarray      # (W, D)
    mean_t: np.ndarray     # (W,)
    mean_x: np.ndarray     # (W, D)
    residual: np.ndarray   # (W,) squared residuals, summed over the D columns
    count: np.ndarray      # (W,) rows in the window

    def at(self, t: np.ndarray) -> np.ndarray:
        """Each window's line evaluated at ``t`` (one time per window)."""
        return self.mean_x + self.slope * (np.asarray(t, dtype=float) - self.mean_t)[:, None]


def window_lines(t: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> WindowLines:
    """Least-squares lines of ``x`` (rows, columns fitted apart) over ``t`` on the rows
    ``[lo, hi)`` of every window. A window whose times are all equal gets slope 0 (its
    mean); an empty one is all zeros. Centre ``t`` first for well-conditioned sums.

    >>> t = np.arange(6.0) - 2.5
    >>> lines = window_lines(t, (3 * t + 1)[:, None], np.array([0, 2]), np.array([4, 6]))
    >>> lines.slope.ravel().tolist(), lines.at(t[[0, 5]]).ravel().tolist()
    ([3.0, 3.0], [-6.5, 8.5])
    """
    n = (hi - lo).astype(float)
    st = window_sums(t, lo, hi)
    stt = window_sums(t * t, lo, hi)
    sx = window_sums(x, lo, hi)
    stx = window_sums(t[:, None] * x, lo, hi)
    sxx = window_sums(x * x, lo, hi)
    spread = n * stt - st * st
    with np.errstate(divide="ignore", invalid="ignore"):
        covariance = n[:, None] * stx - st[:, None] * sx
        slope = np.where(spread[:, None] > 1e-9 * np.maximum(n * n, 1)[:, None], covariance / spread[:, None], 0.0)
        residual = sxx - sx * sx / n[:, None] - slope * covariance / n[:, None]
        mean_t = np.where(n > 0, st / n, 0.0)
        mean_x = np.where(n[:, None] > 0, sx / n[:, None], 0.0)
    return WindowLines(np.nan_to_num(slope), mean_t, mean_x,
                       np.maximum(np.nan_to_num(residual), 0.0).sum(axis=1), n)
