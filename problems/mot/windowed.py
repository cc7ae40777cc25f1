"""Least-squares lines over sliding windows of rows, all windows at once by cumulative sums.

Cutting tracks where their velocity jumps (:mod:`.hops`) and smoothing a track's boxes
(:mod:`.smoothing`) both fit a line to every window of a track's detections; one pass of
cumulative sums gives every window's sums, so no window is looped over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["window_sums", "WindowLines", "window_lines"]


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
