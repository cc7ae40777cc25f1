"""Per-frame partial-injection moves of frame assignment: a detection changes its track (or
becomes a false positive), swapping with the detection that held that track, so every frame
stays a partial injection of detections into tracks."""

from __future__ import annotations

import numpy as np


class InjectionChains:
    """Chains of per-detection labels ``(reads, N)`` (``T`` = false positive), started from
    every detection a false positive (feasible; the hot start scrambles it).

    A move picks detection ``d`` (frame ``f``, label ``t``) and a new label ``t' ≠ t``:

    - ``t'`` a track held by ``d'``: the two exchange labels (four variables);
    - ``t'`` a free track: its dummy detection lets go of it, and ``t``, when a real track,
      passes to the dummy (three or four);
    - ``t'`` false positive: ``t`` passes to the dummy (three).
    """

    def __init__(self, problem, reads: int, rng: np.random.Generator):
        self.problem = problem
        self.num_items = problem.num_detections
        T = problem.num_tracks
        self.labels = np.full((reads, self.num_items), T, dtype=np.int64)
        self.owner = np.full((reads, problem.num_frames, T), -1, dtype=np.int64)
        self._pending = None

    def propose(self, rng):
        problem, T = self.problem, self.problem.num_tracks
        var = problem.variable
        reads = len(self.labels)
        rows = np.arange(reads)
        d = rng.integers(self.num_items, size=reads)
        f = problem.frame_of[d]
        local, dummy = d - problem.first[f], problem.counts[f]
        t = self.labels[rows, d]
        new = rng.integers(T, size=reads)
        new = np.where(new >= t, new + 1, new)           # uniform over the T labels ≠ t
        real_new, real_old = new < T, t < T
        other = np.where(real_new, self.owner[rows, f, np.minimum(new, T - 1)], -1)
        swap = other >= 0
        other_local = np.where(swap, other - problem.first[f], 0)
        safe_new, safe_old = np.minimum(new, T - 1), np.minimum(t, T - 1)
        # Slots: (d, t) off; (d, t') on; then t' taken from its holder (d' or the dummy),
        # or, for t' = false positive, t given to the dummy; last, t to d' or the dummy.
        variables = np.stack([
            var(f, local, t),
            var(f, local, new),
            np.where(swap, var(f, other_local, safe_new),
                     np.where(real_new, var(f, dummy, safe_new),
                              var(f, dummy, safe_old))),
            np.where(swap, var(f, other_local, t), var(f, dummy, safe_old)),
        ], 1)
        directions = np.stack([
            np.full(reads, -1),
            np.full(reads, 1),
            np.where(real_new, -1, 1),
            np.where(swap | (real_new & real_old), 1, 0),
        ], 1)
        self._pending = (d, f, t, new, other, swap)
        return variables, directions

    def accept(self, mask):
        d, f, t, new, other, swap = (x[mask] for x in self._pending)
        rows = np.flatnonzero(mask)
        T = self.problem.num_tracks
        self.labels[rows, d] = new
        s = swap
        self.labels[rows[s], other[s]] = t[s]
        real_new, real_old = new < T, t < T
        self.owner[rows[real_old], f[real_old], t[real_old]] = np.where(s, other, -1)[real_old]
        self.owner[rows[real_new], f[real_new], new[real_new]] = d[real_new]

    def samples(self):
        return np.atleast_2d(self.problem.encode(self.labels))
