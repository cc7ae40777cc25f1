"""The trackers practitioners install, run on qvision's MOTData: one function per peer.

Every adapter takes plain detections (``MOTData`` with ids ``-1``) and returns tracks as
``MOTData`` (ids >= 1), so the benchmark scores all of them with the same TrackEval call.
No images exist here, so appearance and camera-motion parts of the peers are off. An
unknown confidence (``-1``) is given to the peers as 1.0.

Peers and where they come from (``pip install -e ".[peers]"``, then norfair without its
NumPy < 2 pin: ``pip install --no-deps norfair==2.3.0``; it runs under NumPy 2):

- ``trackers`` (Roboflow): SORT, ByteTrack, OC-SORT, BoT-SORT (CMC off), C-BIoU: labels
  given boxes (the box each track is matched to).
- ``norfair``: IoU distance, reports each live track's Kalman estimate every frame, also
  while its detections are missing.
- ``motpy``: reports active tracks' filtered boxes every frame.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from qvision.problems.mot import MOTData

__all__ = ["PEERS", "FILLS", "run_peer"]


def _confidence(data: MOTData) -> np.ndarray:
    return np.where(data.conf < 0, 1.0, np.clip(data.conf, 0, 1))


def _frames(data: MOTData):
    lo, hi = data.frame_range
    for frame in range(lo, hi + 1):
        yield frame, np.flatnonzero(data.frames == frame)


def _rows_to_mot(rows: list[tuple[int, int, float, float, float, float]]) -> MOTData:
    if not rows:
        return MOTData(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0))
    a = np.asarray(rows, dtype=float)
    ids = np.unique(a[:, 1], return_inverse=True)[1] + 1
    return MOTData(a[:, 0].astype(np.int64), ids.astype(np.int64), a[:, 2:6], np.ones(len(a)))


def _roboflow(name: str, **kwargs) -> Callable[[MOTData], MOTData]:
    def run(data: MOTData) -> MOTData:
        import supervision as sv
        import trackers

        tracker = getattr(trackers, name)(**kwargs)
        conf = _confidence(data)
        rows = []
        for frame, idx in _frames(data):
            box = data.boxes[idx]
            xyxy = np.hstack([box[:, :2], box[:, :2] + box[:, 2:]]) if len(idx) else np.zeros((0, 4))
            out = tracker.update(sv.Detections(xyxy=xyxy.astype(np.float32),
                                               confidence=conf[idx].astype(np.float32),
                                               class_id=np.zeros(len(idx), dtype=int)))
            ids = out.tracker_id if out.tracker_id is not None else np.zeros(0)
            for (x1, y1, x2, y2), t in zip(out.xyxy, ids):
                if t >= 0:  # -1: a box the tracker has not confirmed
                    rows.append((frame, int(t), x1, y1, x2 - x1, y2 - y1))
        return _rows_to_mot(rows)
    return run


def _norfair(kalman: str | None = None, **kwargs) -> Callable[[MOTData], MOTData]:
    def run(data: MOTData) -> MOTData:
        import norfair

        if kalman == "filterpy":
            kwargs["filter_factory"] = norfair.FilterPyKalmanFilterFactory()
        tracker = norfair.Tracker(distance_function="iou", **kwargs)
        conf = _confidence(data)
        rows = []
        for frame, idx in _frames(data):
            dets = [norfair.Detection(np.array([b[:2], b[:2] + b[2:]]), scores=np.full(2, c))
                    for b, c in zip(data.boxes[idx], conf[idx])]
            for obj in tracker.update(dets):
                (x1, y1), (x2, y2) = obj.estimate
                if x2 > x1 and y2 > y1:
                    rows.append((frame, obj.id, x1, y1, x2 - x1, y2 - y1))
        return _rows_to_mot(rows)
    return run


def _motpy(**active) -> Callable[[MOTData], MOTData]:
    def run(data: MOTData) -> MOTData:
        import motpy

        tracker = motpy.MultiObjectTracker(dt=1 / 25)
        conf = _confidence(data)
        rows = []
        for frame, idx in _frames(data):
            tracker.step([motpy.Detection(box=np.r_[b[:2], b[:2] + b[2:]], score=c)
                          for b, c in zip(data.boxes[idx], conf[idx])])
            for t in tracker.active_tracks(**active):
                x1, y1, x2, y2 = t.box
                if x2 > x1 and y2 > y1:
                    rows.append((frame, hash(t.id) & 0x7FFFFFFF, x1, y1, x2 - x1, y2 - y1))
        return _rows_to_mot(rows)
    return run


# Defaults, then one obvious tuning each: report every box from the first frame on
# (these sequences are short, so confirmation delays cost a large share of them).
PEERS: dict[str, Callable[[MOTData], MOTData]] = {
    "SORT": _roboflow("SORTTracker", frame_rate=25),
    "SORT, no confirmation delay": _roboflow("SORTTracker", frame_rate=25, minimum_consecutive_frames=1),
    "ByteTrack": _roboflow("ByteTrackTracker", frame_rate=25),
    "ByteTrack, no confirmation delay": _roboflow("ByteTrackTracker", frame_rate=25, minimum_consecutive_frames=1),
    "OC-SORT": _roboflow("OCSORTTracker", frame_rate=25),
    "OC-SORT, no confirmation delay": _roboflow("OCSORTTracker", frame_rate=25, minimum_consecutive_frames=1),
    "BoT-SORT (no CMC)": _roboflow("BoTSORTTracker", frame_rate=25, enable_cmc=False),
    "BoT-SORT (no CMC), no confirmation delay": _roboflow("BoTSORTTracker", frame_rate=25, enable_cmc=False,
                                                          minimum_consecutive_frames=1),
    "C-BIoU": _roboflow("CBIoUTracker", frame_rate=25),
    "norfair": _norfair(distance_threshold=0.7),
    "norfair, no initialization delay": _norfair(distance_threshold=0.7, initialization_delay=0),
    # norfair's demos/motmetrics4norfair (its MOTChallenge example): IoU distance, threshold
    # 0.9, hit counter 8, pointwise hit counter 3, filterpy Kalman; here with no
    # initialisation delay and a detection threshold of 0.01 (its metrics test's), since
    # the demo's 0.5 would drop every box of a detector that scores all boxes 0.5.
    "norfair (MOTChallenge demo settings)": _norfair(
        "filterpy", distance_threshold=0.9, hit_counter_max=8, pointwise_hit_counter_max=3,
        initialization_delay=0, detection_threshold=0.01),
    "motpy": _motpy(),
    "motpy, min 1 step alive": _motpy(min_steps_alive=1),
    # motpy's README example reads active_tracks with a minimum age and a staleness limit.
    "motpy, min 1 step alive, max staleness 2": _motpy(min_steps_alive=1, max_staleness=2),
}
# Peers whose output includes boxes no detection gave (Kalman estimates while unseen).
FILLS = {name for name in PEERS if name.startswith(("norfair", "motpy"))}


def run_peer(name: str, data: MOTData) -> MOTData:
    """Tracks of peer ``name`` on ``data``; ImportError names the missing package."""
    return PEERS[name](data)
