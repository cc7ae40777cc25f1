"""The reference method of thesis 5.2.9: greedy tracklet matching with an oracle start.

The first tracklet of every robot is given its true id (the oracle); every other tracklet,
in order of its first frame, joins the spatially closest *inactive* robot track — one whose
last tracklet ended before this one starts, at most ``window`` frames earlier — or stays
unassigned. The thesis runs it on DeepSORT's tracklets; here it runs on the same tracklets
as the optimiser, so the comparison isolates the matching.

Beside it, two oracle trackers over the game's boxes (their identities ignored), relinked by
a full tracker (:func:`qvision.boxes.track_boxes`, DeepSORT's motion part):

- :func:`tracker_oracle` gives each track the robot it overlaps most in the ground truth
  (issue 29's reading: the ceiling of the tracker's own tracks);
- :func:`oracle_deepsort` is the thesis' 5.2.9 in full: the tracker's first track of each
  robot gets its true id, and the greedy matcher above links the rest.
"""

from __future__ import annotations

import numpy as np

from qvision.boxes import track_boxes
from qvision.errors import ValidationError

from .features import field_trajectories
from .game import Game

__all__ = ["greedy_oracle", "tracker_oracle", "oracle_deepsort", "oracle_deepsort_windows", "WINDOWS"]

WINDOWS = (30, 150, 300, 900, 1800, 3600, 5400)  # re-identification windows of Table 5.3, frames


def greedy_oracle(game: Game, truth: np.ndarray, window: int = 900, *, trajectories=None) -> np.ndarray:
    """Robot of every tracklet (``-1``: unassigned) by the oracle greedy matcher.

    Parameters
    ----------
    game : Game
    truth : (M,) int
        True robot of every tracklet (``-1`` for false positives), for the oracle start.
    window : int
        Re-identification window in frames.
    trajectories : (positions, velocities), optional
        :func:`~.features.field_trajectories` of the game, when already computed.
    """
    if window < 1:
        raise ValidationError("window", f"is {window}", "use at least 1 frame")
    t = game.tracklets
    M, N = t.num_tracklets, game.log.num_robots
    truth = np.asarray(truth)
    if truth.shape != (M,):
        raise ValidationError("truth", f"has shape {truth.shape}, expected ({M},)", "give one robot per tracklet")
    position = (trajectories or field_trajectories(game))[0]
    bounds = t.bounds()
    start, end = t.frame[bounds[:-1]], t.frame[bounds[1:] - 1]
    first_pos, last_pos = position[bounds[:-1]], position[bounds[1:] - 1]
    order = np.argsort(start, kind="stable")
    oracle = np.full(M, False)
    for robot in range(N):
        mine = order[truth[order] == robot]
        if len(mine):
            oracle[mine[0]] = True
    out = np.full(M, -1)
    track_end = np.full(N, -np.inf)          # last frame of each robot's track so far
    track_pos = np.full((N, 2), np.nan)
    started = np.zeros(N, dtype=bool)
    for j in order:
        if oracle[j]:
            robot = truth[j]
        else:
            free = started & (track_end < start[j]) & (start[j] - track_end <= window)
            if not free.any():
                continue
            distance = np.where(free, np.linalg.norm(track_pos - first_pos[j], axis=1), np.inf)
            robot = int(np.argmin(distance))
        if track_end[robot] >= start[j]:  # the oracle's own tracklet may overlap a greedy pick
            continue
        out[j] = robot
        started[robot] = True
        track_end[robot], track_pos[robot] = end[j], last_pos[j]
    return out


def _tracks(game: Game, max_age, iou_threshold) -> np.ndarray:
    """Track of every box row of ``game``, linked afresh frame by frame."""
    if not isinstance(max_age, (int, np.integer)) or isinstance(max_age, bool) or max_age < 0:
        raise ValidationError("max_age", f"is {max_age!r}", "use a whole number of frames >= 0")
    t = game.tracklets
    order = np.lexsort((np.arange(len(t.frame)), t.frame))  # the tracker reads frame by frame
    track = np.empty(len(t.frame), dtype=np.int64)
    track[order] = track_boxes(t.frame[order], t.box[order], iou_threshold=iou_threshold, max_age=max_age)
    return track


def oracle_deepsort(game: Game, window: int = 300, *, max_age: int = 30,
                    iou_threshold: float = 0.3) -> tuple[Game, np.ndarray]:
    """The thesis' reference method (5.2.9) on a game's boxes: a tracker's tracks (kept
    ``max_age`` frames unseen), the first track of each robot given its true id, the others
    matched greedily within ``window`` frames (:func:`greedy_oracle`). Returns the game
    with the tracks as its tracklets and the robot of each track; score it with
    :meth:`~.metrics.MPIRScorer.score_tracklets` of that game."""
    tracks, robots = oracle_deepsort_windows(game, (window,), max_age=max_age, iou_threshold=iou_threshold)
    return tracks, robots[window]


def oracle_deepsort_windows(game: Game, windows, *, max_age: int = 30,
                            iou_threshold: float = 0.3) -> tuple[Game, dict[int, np.ndarray]]:
    """:func:`oracle_deepsort` at several windows, the tracks and their truth found once."""
    from dataclasses import replace

    from .game import Tracklets
    from .synthetic import tracklet_truth

    t = game.tracklets
    tracks = replace(game, tracklets=Tracklets(t.frame, _tracks(game, max_age, iou_threshold), t.box, t.team_prob))
    truth = tracklet_truth(tracks)
    trajectories = field_trajectories(tracks)
    return tracks, {w: greedy_oracle(tracks, truth, w, trajectories=trajectories) for w in windows}


def tracker_oracle(game: Game, *, max_age: int = 30, iou_threshold: float = 0.3) -> np.ndarray:
    """Robot of every box (``-1``: none) by the oracle tracker baseline: the boxes linked
    afresh by :func:`qvision.boxes.track_boxes` (a track kept ``max_age`` frames unseen:
    DeepSORT's motion part at its usual 30), each track given the robot most of its boxes
    match in the ground truth. Score it with :meth:`~.metrics.MPIRScorer.score`."""
    from .metrics import majority_robots, match_boxes

    track = _tracks(game, max_age, iou_threshold)
    majority, _ = majority_robots(track, match_boxes(game), int(track.max(initial=-1)) + 1, game.log.num_robots)
    return majority[track]
