"""Tracking a stream: frames in one at a time, tracks out with a fixed latency.

:class:`OnlineTracker` keeps the frames it has not yet given out and a short history of the
ones it has. Every ``refresh`` frames it solves that sliding window as ``qvision track``
solves a sequence (:func:`~.tracker.track_detections`: similarity, windowed problem,
linking, re-identification) and ties the window's tracks to the ids already given out by
the history's detections (a linear sum assignment, :class:`~.window_stitching.TrackStitching`).
A frame is given out once ``latency`` later frames have arrived, with the ids of the
latest solve, which saw at least ``latency − refresh + 1`` frames after it; ids given out
never change. Boxes missed inside a track are filled as the offline tracker fills them,
from the detections on both sides of the gap (both are known when the frame goes out).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qvision.errors import ValidationError

from .config import FILLED_CONF, TrackingConfig, tracking_options
from .motchallenge import MOTData

__all__ = ["OnlineTracker", "track_online", "DEFAULT_LATENCY"]

DEFAULT_LATENCY = 30  # frames: 1.2 s at 25 fps
# Frames of given-out history each solve sees before the frames still open: enough for the
# similarity's gap and for a fragment's motion at its end (re-identification). (measured:
# docs/guide/defaults.md)
HISTORY = 60


def _empty() -> MOTData:
    return MOTData(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0))


class OnlineTracker:
    """Frame-by-frame tracks with a fixed latency of ``latency`` frames.

    Parameters
    ----------
    latency : int
        Frames that must arrive after a frame before its boxes are given out (0: at once).
    refresh : int, optional
        Frames between solves (default ``max(1, latency // 3)``, at most ``latency`` + 1).
    history : int
        Given-out frames each solve keeps as context.
    **options
        For :func:`~.tracker.track_detections` (``solver``, ``model``, ``max_gap``, ...).

    Examples
    --------
    >>> from qvision.problems.mot import read_mot, sample_sequence, strip_ids
    >>> detections = strip_ids(read_mot(sample_sequence("TUD-Campus")["test"]))
    >>> tracker = OnlineTracker(latency=10)
    >>> first = detections.frame_range[0]
    >>> out = [tracker.update(f, detections.boxes[detections.frames == f]) for f in range(first, first + 15)]
    >>> sorted(set(np.concatenate([o.frames for o in out]).tolist())) == list(range(first, first + 5))
    True
    """

    def __init__(self, latency: int = DEFAULT_LATENCY, *, refresh: int | None = None,
                 history: int = HISTORY, **options: Any) -> None:
        for name, value in (("latency", latency), ("history", history)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValidationError(name, f"is {value!r}", "use a whole number of frames >= 0")
        refresh = max(1, latency // 3) if refresh is None else refresh
        if not isinstance(refresh, (int, np.integer)) or not 1 <= refresh <= latency + 1:
            raise ValidationError("refresh", f"is {refresh!r}",
                                  f"use 1 to latency + 1 = {latency + 1} frames between solves")
        self.latency, self.refresh, self.history = int(latency), int(refresh), int(history)
        # each solve is read for its labels only: no boxes filled or smoothed there
        config, self.solver_params = tracking_options(options, TrackingConfig(progress=False, workers=0))
        self.config = config.replace(fill=False, smooth=0)
        self.max_gap = self.config.max_gap
        self._frames: list[np.ndarray] = []
        self._boxes: list[np.ndarray] = []
        self._conf: list[np.ndarray] = []
        self._newest: int | None = None
        self._next_out: int | None = None    # first frame not given out yet
        self._solved_until: int | None = None
        self._window_start: int | None = None  # first frame of the latest solve
        self._labels: dict[int, int] = {}    # global detection -> id, from the latest solve
        self._given: dict[int, int] = {}     # global detection -> id given out
        self._last_seen: dict[int, tuple[int, np.ndarray]] = {}  # id -> (frame, box) given out
        self._next_id = 1
        self.solves = 0

    # -- input ----------------------------------------------------------------------------
    def update(self, frame: int, boxes, conf=None) -> MOTData:
        """Take frame ``frame``'s boxes ``(k, 4)`` (left, top, width, height) and return the
        rows of every frame that became ``latency`` frames old (ids >= 1; filled boxes have
        confidence −2). Frames must come in increasing order; skipped frames are empty."""
        boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
        conf = np.full(len(boxes), -1.0) if conf is None else np.asarray(conf, dtype=float).reshape(-1)
        if len(conf) != len(boxes):
            raise ValidationError("conf", f"has {len(conf)} values for {len(boxes)} boxes",
                                  "give one confidence per box, or none")
        if not np.isfinite(boxes).all() or (len(boxes) and (boxes[:, 2:] <= 0).any()):
            raise ValidationError("boxes", "hold NaN, infinite or non-positive sizes",
                                  "give (left, top, width, height) rows with positive sizes")
        frame = int(frame)
        if self._newest is not None and frame <= self._newest:
            raise ValidationError("frame", f"{frame} does not follow frame {self._newest}",
                                  "feed frames in increasing order")
        if self._next_out is None:
            self._next_out = frame
        self._newest = frame
        self._frames.append(np.full(len(boxes), frame, dtype=np.int64))
        self._boxes.append(boxes)
        self._conf.append(conf)
        due = frame - self.latency
        if due < self._next_out:
            return _empty()
        if self._solved_until is None or frame - self._solved_until >= self.refresh or due > self._solved_until:
            self._solve()
        return self._give_out(due)

    def finish(self) -> MOTData:
        """Solve once more and give out every frame still held (the stream has ended)."""
        if self._newest is None or self._next_out is None or self._next_out > self._newest:
            return _empty()
        if self._solved_until != self._newest:
            self._solve()
        return self._give_out(self._newest)

    # -- internals ------------------------------------------------------------------------
    def _all(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if len(self._frames) > 1:  # one array per stream, not one per frame
            self._frames = [np.concatenate(self._frames)]
            self._boxes = [np.vstack(self._boxes)]
            self._conf = [np.concatenate(self._conf)]
        return self._frames[0], self._boxes[0], self._conf[0]

    def _solve(self) -> None:
        from .tracker import track_detections
        from .window_stitching import stitch

        frames, boxes, conf = self._all()
        lo = self._next_out - self.history
        self._window_start = lo
        members = np.flatnonzero(frames >= lo)
        self._solved_until = self._newest
        self.solves += 1
        if not len(members):
            self._labels = {}
            return
        window = MOTData(frames[members], np.full(len(members), -1), boxes[members], conf[members])
        labels = track_detections(window, self.config, **self.solver_params).labels
        old = np.array([self._given.get(int(g), -1) for g in members])
        given = frames[members] < self._next_out
        # the solve's tracks that continue given-out ids keep them (one to one); the rest are new
        mapping = stitch(old[given], labels[given]) if given.any() else {}
        for t in np.unique(labels[labels >= 0]):
            if mapping.get(int(t), -1) < 0:
                mapping[int(t)] = self._next_id
                self._next_id += 1
        self._labels = {int(g): mapping[int(t)] for g, t in zip(members, labels) if t >= 0}

    def _give_out(self, until: int) -> MOTData:
        """Rows of frames ``_next_out..until``, ids fixed from now on."""
        frames, boxes, conf = self._all()
        rows = []
        ahead: dict[int, tuple[int, np.ndarray]] = {}  # id -> its first later box in the solve
        for g, t in self._labels.items():
            if frames[g] > until and (t not in ahead or frames[g] < ahead[t][0]):
                ahead[t] = (int(frames[g]), boxes[g])
        start = int(np.searchsorted(frames, self._next_out))
        stop = int(np.searchsorted(frames, until, side="right"))
        by_frame: dict[int, list[int]] = {}
        for g in range(start, stop):
            by_frame.setdefault(int(frames[g]), []).append(g)
        for frame in range(self._next_out, until + 1):
            seen = set()
            for g in by_frame.get(frame, []):
                t = self._labels.get(g, -1)
                if t < 0 or t in seen:
                    continue
                seen.add(t)
                self._given[g] = t
                rows.append((frame, t, *boxes[g], conf[g]))
                self._last_seen[t] = (frame, boxes[g])
            # a track seen before and after this frame, but not in it: interpolate
            for t, (last_frame, last_box) in self._last_seen.items():
                if t in seen or last_frame >= frame:
                    continue
                later = self._next_box(t, frame, until, ahead)
                if later is None:
                    continue
                later_frame, later_box = later
                share = (frame - last_frame) / (later_frame - last_frame)
                rows.append((frame, t, *(last_box + share * (later_box - last_box)), FILLED_CONF))
        self._next_out = until + 1
        # a track last seen before the latest solve's window can no longer be continued
        # (solves tie ids through their window's detections only): forget it, so a long
        # stream stays fast
        self._last_seen = {t: seen for t, seen in self._last_seen.items() if seen[0] >= self._window_start}
        if not rows:
            return _empty()
        a = np.array(rows, dtype=float)
        return MOTData(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:6], a[:, 6])

    def _next_box(self, track: int, frame: int, until: int, ahead) -> tuple[int, np.ndarray] | None:
        """The track's next box after ``frame`` in the latest solve, if any."""
        frames, boxes, _ = self._all()
        lo = int(np.searchsorted(frames, frame, side="right"))
        hi = int(np.searchsorted(frames, until, side="right"))
        for g in range(lo, hi):  # frames still to give out in this call
            if self._labels.get(g) == track:
                return int(frames[g]), boxes[g]
        return ahead.get(track)


def track_online(detections: MOTData, latency: int = DEFAULT_LATENCY, **options: Any) -> MOTData:
    """Feed ``detections`` frame by frame to an :class:`OnlineTracker` and collect its rows
    (what a stream would have given out, in the order it would have)."""
    tracker = OnlineTracker(latency, **options)
    parts = []
    lo, hi = detections.frame_range
    bounds = np.searchsorted(detections.frames, np.arange(lo, hi + 2))
    for frame in range(lo, hi + 1):
        rows = slice(bounds[frame - lo], bounds[frame - lo + 1])
        parts.append(tracker.update(frame, detections.boxes[rows], detections.conf[rows]))
    parts.append(tracker.finish())
    parts = [p for p in parts if len(p)]
    if not parts:
        return _empty()
    return MOTData(np.concatenate([p.frames for p in parts]), np.concatenate([p.ids for p in parts]),
                   np.vstack([p.boxes for p in parts]), np.concatenate([p.conf for p in parts]))
