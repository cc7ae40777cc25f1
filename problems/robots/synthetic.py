"""Synthetic RoboCup SPL games with ground truth (the recordings of thesis 5.2.1 are not
public): robots chasing a ball on a 9 × 6 m field seen by one static perspective camera,
a tracker that fragments tracks at occlusions, referees, false-positive tracklets, and a
Game Controller log with noisy self-localisation, fallen events and penalties.

Every random choice comes from one seeded generator, so a seed names a game.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvision.boxes import track_boxes
from qvision.errors import ValidationError

from .game import (
    MAX_GAME_FRAMES,
    TRACKERS,
    Camera,
    Game,
    GameLog,
    GroundTruth,
    Tracklets,
)

__all__ = ["GameSettings", "generate_game", "tracklet_truth"]

ROBOT_HEIGHT, ROBOT_WIDTH = 0.58, 0.30  # NAO, metres
FALLEN_HEIGHT, FALLEN_WIDTH = 0.22, 0.58
REFEREE_HEIGHT, REFEREE_WIDTH = 1.80, 0.50
# The motion tracker's settings: SORT's IoU gate, and a track kept for a third of a second
# unseen (one robot hidden behind another for longer comes back on a new track).
TRACKER_IOU, TRACKER_MAX_AGE = 0.3, 10


@dataclass(frozen=True)
class GameSettings:
    """Difficulty knobs of :func:`generate_game` (defaults: a typical game).

    Attributes
    ----------
    frames, fps : the video.
    robots_per_team : robots of each team.
    speed : walking speed, m/s.
    loc_noise : standard deviation of self-localisation, metres, per team.
    divergence_rate : self-localisation divergence episodes per robot and minute.
    centre_team : a team (0 or 1) whose robots report the field centre most of the time
        (the software fault of the thesis' sequence 8), or ``None``.
    jersey_accuracy : mean probability the jersey classifier gives the right team.
    miss_rate : probability a visible robot is not detected in a frame.
    break_rate : tracker fragmentations per tracklet and second, away from occlusions.
    fall_rate, fallen_flag_recall, false_fallen_rate : falls per robot and minute, share of
        falls the robot logs, false fallen events per robot and minute.
    penalty_rate : penalties per robot and minute (each 30–45 s, robot off the field).
    false_tracklet_rate : false-positive tracklets per second.
    referees : referees walking on the field (they occlude robots).
    tracker : how boxes become tracklets. ``"pure"``: from the truth, a tracklet breaks
        at occlusions and at ``break_rate`` but never carries two robots (the thesis'
        tracklets in spirit, kinder than a field); ``"motion"``: the frame's boxes, with
        no identity, linked by a SORT-style tracker (:func:`qvision.boxes.track_boxes`),
        which swaps identical robots where they cross, as trackers on a field do.
    """

    frames: int = 5000
    fps: float = 30.0
    robots_per_team: int = 5
    speed: float = 0.25
    loc_noise: tuple[float, float] = (0.25, 0.35)
    divergence_rate: float = 0.3
    centre_team: int | None = None
    jersey_accuracy: float = 0.8
    miss_rate: float = 0.03
    break_rate: float = 0.02
    fall_rate: float = 0.4
    fallen_flag_recall: float = 0.8
    false_fallen_rate: float = 0.1
    penalty_rate: float = 0.12
    false_tracklet_rate: float = 0.25
    referees: int = 2
    tracker: str = "pure"

    def check(self) -> None:
        if not isinstance(self.frames, (int, np.integer)) or isinstance(self.frames, bool) or \
                not 30 <= self.frames <= MAX_GAME_FRAMES:
            raise ValidationError("frames", f"is {self.frames!r}", f"generate a whole number of frames "
                                  f"from 30 (1 s) to {MAX_GAME_FRAMES:,} (almost two hours)")
        if self.robots_per_team < 1:
            raise ValidationError("robots_per_team", f"is {self.robots_per_team}", "use at least 1")
        if self.centre_team not in (None, 0, 1):
            raise ValidationError("centre_team", f"is {self.centre_team!r}", "use 0, 1 or None")
        if not 0.5 <= self.jersey_accuracy <= 1:
            raise ValidationError("jersey_accuracy", f"is {self.jersey_accuracy}", "use a value in [0.5, 1]")
        if self.tracker not in TRACKERS:
            raise ValidationError("tracker", f"is {self.tracker!r}", f"use one of {', '.join(TRACKERS)}")
        for name in ("miss_rate", "fallen_flag_recall"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValidationError(name, f"is {getattr(self, name)}", "use a probability in [0, 1]")


def _boxes(camera: Camera, xy: np.ndarray, height, width) -> np.ndarray:
    """Image boxes ``(n, 4)`` of upright cuboids standing at field points ``xy``."""
    n = len(xy)
    foot = camera.project(np.column_stack([xy, np.zeros(n)]))
    head = camera.project(np.column_stack([xy, np.broadcast_to(height, n)]))
    h = np.maximum(foot[:, 1] - head[:, 1], 1.0)
    w = h * np.asarray(width) / np.asarray(height)
    return np.column_stack([foot[:, 0] - w / 2, foot[:, 1] - h, w, h])


def _rows_of(mask: np.ndarray) -> list[np.ndarray]:
    """The column indices of each row's ``True`` entries (``np.flatnonzero`` of every row)."""
    rows, columns = np.nonzero(mask)
    return np.split(columns, np.cumsum(np.bincount(rows, minlength=len(mask)))[:-1])


COVER_CHUNK_FRAMES = 4096  # frames whose pairwise covers are computed at once (a few MiB)


def _covered_frames(boxes: np.ndarray, depth: np.ndarray, occluders: np.ndarray, occluder_depth: np.ndarray,
                    present: np.ndarray | None = None) -> np.ndarray:
    """Share of each box covered by the nearer of the occluders (the largest single cover),
    for every frame at once: boxes ``(F, n, 4)`` against occluders ``(F, m, 4)``, of which
    only the ``present`` ones ``(F, m)`` cover. Every step is elementwise, so each number
    is the one a frame-by-frame loop computes."""
    frames, count = boxes.shape[:2]
    out = np.zeros((frames, count))
    if not count or not occluders.shape[1]:
        return out
    for first in range(0, frames, COVER_CHUNK_FRAMES):
        b = boxes[first:first + COVER_CHUNK_FRAMES]
        o = occluders[first:first + COVER_CHUNK_FRAMES]
        x0 = np.maximum(b[:, :, None, 0], o[:, None, :, 0])
        x1 = np.minimum(b[:, :, None, 0] + b[:, :, None, 2], o[:, None, :, 0] + o[:, None, :, 2])
        y0 = np.maximum(b[:, :, None, 1], o[:, None, :, 1])
        y1 = np.minimum(b[:, :, None, 1] + b[:, :, None, 3], o[:, None, :, 1] + o[:, None, :, 3])
        inter = np.maximum(x1 - x0, 0) * np.maximum(y1 - y0, 0)
        share = inter / (b[:, :, 2] * b[:, :, 3])[:, :, None]
        nearer = occluder_depth[first:first + COVER_CHUNK_FRAMES, None, :] < \
            depth[first:first + COVER_CHUNK_FRAMES, :, None] - 1e-9
        if present is not None:
            nearer &= present[first:first + COVER_CHUNK_FRAMES, None, :]
        share[~nearer] = 0.0  # only nearer things cover
        out[first:first + COVER_CHUNK_FRAMES] = share.max(axis=2)
    return out


HALF_FIELD = (4.5, 3.0)  # metres from the centre to the touch and goal lines


def _intervals(rng, rate_per_min: float, duration: float, length: tuple[float, float], count: int):
    """Random non-overlapping ``(who, start, end)`` intervals for ``count`` actors."""
    rows = []
    for who in range(count):
        t = rng.exponential(60.0 / rate_per_min) if rate_per_min > 0 else np.inf
        while t < duration:
            end = t + rng.uniform(*length)
            rows.append((who, t, min(end, duration)))
            t = end + rng.exponential(60.0 / rate_per_min)
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def _active(intervals: np.ndarray, who: int, t: np.ndarray) -> np.ndarray:
    mine = intervals[intervals[:, 0] == who]
    return np.any((t[:, None] >= mine[None, :, 1]) & (t[:, None] < mine[None, :, 2]), axis=1)


def generate_game(seed: int | None = 0, settings: GameSettings | None = None, *, name: str | None = None) -> Game:
    """A synthetic game with ground truth; see :class:`GameSettings` for the knobs."""
    s = settings or GameSettings()
    s.check()
    rng = np.random.default_rng(seed)
    frames, fps = int(s.frames), float(s.fps)
    n = 2 * s.robots_per_team
    teams = np.repeat([0, 1], s.robots_per_team)
    half_x, half_y = HALF_FIELD
    camera = Camera.looking_at([0.0, -8.0, 4.5], [0.0, 0.3, 0.0], focal=1150.0)
    duration = frames / fps
    times = np.arange(frames) / fps

    # The random numbers are drawn in one order, the one they always had: a seed names the
    # same game as before.
    falls = _intervals(rng, s.fall_rate, duration, (2.0, 8.0), n)
    penalties = _intervals(rng, s.penalty_rate, duration, (30.0, 45.0), n)
    fallen = np.column_stack([_active(falls, i, times) for i in range(n)])
    penalised = np.column_stack([_active(penalties, i, times) for i in range(n)])
    xy = _robot_paths(rng, s, teams, fallen, penalised)
    ref = _referee_paths(rng, s)
    detections, gt_rows, next_id = _robot_detections(rng, s, camera, teams, xy, ref, fallen, penalised)
    false_rows = _false_tracklets(rng, s, camera, ref, next_id)
    det = np.vstack([detections, np.array(false_rows, dtype=np.float64).reshape(-1, 8)])
    if s.tracker == "motion":  # forget the ids: the tracker links the frame's boxes itself
        det = det[np.argsort(det[:, 0], kind="stable")]
        det[:, 1] = track_boxes(det[:, 0], det[:, 2:6], iou_threshold=TRACKER_IOU, max_age=TRACKER_MAX_AGE)
    gt = np.asarray(gt_rows, dtype=np.float64).reshape(-1, 6)
    log = _log(rng, s, xy, teams, times, falls, penalties, penalised, fps)
    game = Game(Tracklets(det[:, 0], det[:, 1], det[:, 2:6], det[:, 6:8]), log, camera, fps, frames,
                (2 * half_x, 2 * half_y), GroundTruth(gt[:, 0], gt[:, 1], gt[:, 2:6]),
                name or f"synthetic-{seed}")
    return game


def _robot_paths(rng, s: GameSettings, teams: np.ndarray, fallen: np.ndarray, penalised: np.ndarray) -> np.ndarray:
    """Every robot's field position in every frame, ``(frames, robots, 2)``."""
    frames, fps, n = int(s.frames), float(s.fps), len(teams)
    half_x, half_y = HALF_FIELD
    # Motion: each robot walks towards its role position, which follows the ball; the two
    # nearest robots of each team go for the ball itself, so play clusters around it.
    side = np.where(teams == 0, -1.0, 1.0)
    roles = np.column_stack([side * rng.uniform(0.5, 3.5, n), rng.uniform(-2.2, 2.2, n)])
    roles[::s.robots_per_team] = np.column_stack([side[::s.robots_per_team] * 4.0, np.zeros(2)])  # keepers
    pos = np.column_stack([side * rng.uniform(0.5, 4.0, n), rng.uniform(-2.8, 2.8, n)])
    ball, ball_v = np.zeros(2), np.zeros(2)
    step = s.speed / fps
    xy = np.zeros((frames, n, 2))
    # What each frame's loop reads of the schedule, once for all frames; np.linalg.norm's
    # own formula and clip as minimum/maximum, so every number is what it was when the loop
    # called them (a seed names the same game as before).
    free = ~penalised & ~fallen
    team_free = [_rows_of(free & (teams == team)[None, :]) for team in (0, 1)]
    entering = penalised & ~np.vstack([np.zeros((1, n), dtype=bool), penalised[:-1]])
    low, high, towards_ball = np.array([-half_x, -half_y]), np.array([half_x, half_y]), np.array([0.4, 0.4])
    minimum, maximum, add = np.minimum, np.maximum, np.add.reduce
    for f in range(frames):
        ball = minimum(maximum(ball + ball_v / fps, low), high)
        ball_v *= 0.97
        target = roles * 0.6 + ball * towards_ball
        offset = pos - ball
        dist_ball = np.sqrt(add(offset * offset, axis=1))
        # the two nearest free robots of each team; both teams' draws in one call (the
        # same numbers as one call per team: the generator's stream runs on)
        chasers = [mine[np.argsort(dist_ball[mine])[:2]] for mine in (team_free[0][f], team_free[1][f])]
        chasers = np.concatenate(chasers)
        if len(chasers):
            target[chasers] = ball + rng.normal(0, 0.15, (len(chasers), 2))
        heading = target - pos
        norm = np.sqrt(add(heading * heading, axis=1, keepdims=True))
        move = heading / maximum(norm, 1e-9) * minimum(norm, step)
        move *= free[f][:, None]
        pos = minimum(maximum(pos + move + rng.normal(0, step * 0.2, (n, 2)), low), high)
        kicker = np.flatnonzero((dist_ball < 0.25) & free[f])
        if len(kicker) and np.linalg.norm(ball_v) < 0.3 and rng.random() < 0.05:
            goal = np.array([-side[kicker[0]] * half_x, 0.0])  # kick roughly at the other goal
            direction = goal - ball + rng.normal(0, 2.0, 2)
            ball_v = direction / np.linalg.norm(direction) * rng.uniform(0.8, 2.0)
        for i in np.flatnonzero(entering[f]):
            pos[i] = [side[i] * rng.uniform(0.5, 2.0), -half_y * rng.choice([-1, 1])]  # re-enters at a sideline
        xy[f] = pos

    return xy


def _referee_paths(rng, s: GameSettings) -> np.ndarray:
    """Every referee's field position in every frame, ``(frames, referees, 2)``."""
    frames, fps = int(s.frames), float(s.fps)
    half_x, half_y = HALF_FIELD
    # Referees: slow walks along and across the field.
    ref = np.zeros((frames, s.referees, 2))
    for r in range(s.referees):
        p = np.array([rng.uniform(-half_x, half_x), rng.uniform(-half_y, half_y)])
        goal = p.copy()
        for f in range(frames):
            if np.linalg.norm(goal - p) < 0.1:
                goal = np.array([rng.uniform(-half_x - 0.5, half_x + 0.5), rng.uniform(-half_y - 0.5, half_y)])
            heading = goal - p
            distance = np.linalg.norm(heading)
            p = p + heading / max(distance, 1e-9) * min(0.5 / fps, distance)
            ref[f, r] = p

    return ref


def _robot_detections(rng, s: GameSettings, camera, teams, xy, ref, fallen, penalised):
    """``(detection rows, ground-truth rows, next tracklet id)``: boxes, occlusion, detection
    and annotation of the robots."""
    frames, fps, n = int(s.frames), float(s.fps), len(teams)
    # Images: boxes, occlusion, detection, annotation. The geometry of every frame at once;
    # the loop over frames draws only the random numbers, in the order it always drew them.
    height = np.where(fallen, FALLEN_HEIGHT, ROBOT_HEIGHT)
    width = np.where(fallen, FALLEN_WIDTH, ROBOT_WIDTH)
    boxes = _boxes(camera, xy.reshape(-1, 2), height.ravel(), width.ravel()).reshape(frames, n, 4)
    depth = camera.depth(np.column_stack([xy.reshape(-1, 2), np.zeros(frames * n)])).reshape(frames, n)
    ref_flat = ref.reshape(-1, 2)
    ref_boxes = _boxes(camera, ref_flat, REFEREE_HEIGHT, REFEREE_WIDTH).reshape(frames, s.referees, 4)
    ref_depth = camera.depth(np.column_stack([ref_flat, np.zeros(len(ref_flat))])).reshape(frames, s.referees)
    on = ~penalised
    covered = np.maximum(_covered_frames(boxes, depth, boxes, depth, on),
                         _covered_frames(boxes, depth, ref_boxes, ref_depth))
    gt_frame, gt_robot = np.nonzero(on & (covered < 0.8))  # annotated: frame by frame, robot by robot
    seen = on & (covered < 0.4)
    # the tracker's conservative thresholds split tracks where robots crowd
    fragment_rate = s.break_rate / fps + np.where(covered > 0.25, 0.04, 0.0)
    on_robots = _rows_of(on)
    rate_lists = fragment_rate.tolist()
    det_frame, det_track, det_robot, det_noise = [], [], [], []
    active = [-1] * n            # tracklet each robot is on now
    last_seen = [-10] * n
    next_id = 0
    random, standard_normal, miss_rate = rng.random, rng.standard_normal, s.miss_rate
    for f in range(frames):
        robots = on_robots[f]
        detected = robots[(random(len(robots)) >= miss_rate) & seen[f, robots]]
        for i in detected.tolist():
            fragment = random() < rate_lists[f][i]
            if active[i] < 0 or f - last_seen[i] > 2 or fragment:  # patience 1: one missed frame
                active[i], next_id = next_id, next_id + 1
            last_seen[i] = f
            det_frame.append(f)
            det_track.append(active[i])
            det_robot.append(i)
            det_noise.append(standard_normal(5))  # the box's jitter (4), then the jersey's
        for i in range(n):
            if f - last_seen[i] > 2:
                active[i] = -1
    gt_rows = np.column_stack([gt_frame, gt_robot, boxes[gt_frame, gt_robot]])
    det_frame, det_robot = np.array(det_frame, dtype=np.int64), np.array(det_robot, dtype=np.int64)
    noise = np.array(det_noise).reshape(-1, 5)
    box = boxes[det_frame, det_robot] + (0.03 * boxes[det_frame, det_robot, 3])[:, None] * noise[:, :4] \
        * np.array([1, 1, 0.5, 0.5])
    box[:, 2:] = np.maximum(box[:, 2:], 2.0)
    p_right = np.minimum(np.maximum(s.jersey_accuracy + 0.15 * noise[:, 4], 0.0), 1.0)
    first_team = teams[det_robot] == 0
    detections = np.column_stack([det_frame, det_track, box, np.where(first_team, p_right, 1 - p_right),
                                 np.where(first_team, 1 - p_right, p_right)])

    return detections, gt_rows, next_id


def _false_tracklets(rng, s: GameSettings, camera, ref, next_id: int) -> list[tuple]:
    """Rows of false-positive tracklets, ids from ``next_id`` on."""
    frames, duration = int(s.frames), int(s.frames) / float(s.fps)
    half_x, half_y = HALF_FIELD
    # False-positive tracklets: short, anywhere on the field (often at a referee's legs).
    count = rng.poisson(s.false_tracklet_rate * duration)
    false_rows = []
    for _ in range(count):
        start = rng.integers(0, frames)
        length = int(rng.integers(3, 45))
        at = ref[start, rng.integers(s.referees)] if s.referees and rng.random() < 0.5 else \
            np.array([rng.uniform(-half_x, half_x), rng.uniform(-half_y, half_y)])
        box = _boxes(camera, at[None], ROBOT_HEIGHT, ROBOT_WIDTH)[0]
        for f in range(start, min(start + length, frames)):
            b = box + rng.normal(0, 0.03 * box[3], 4) * np.array([1, 1, 0.3, 0.3])
            p = rng.uniform(0, 1)
            false_rows.append((f, next_id, *b, p, 1 - p))
        next_id += 1

    return false_rows


def _log(rng, s: GameSettings, xy, teams, times, falls, penalties, penalised, fps) -> GameLog:
    """The Game Controller's view: 1 Hz positions with noise, divergence and drift while
    penalised; fallen events as flagged by the robots (missed, jittered, false)."""
    n = len(teams)
    frames = len(times)
    duration = frames / fps
    stamps = np.arange(0.0, duration + 1e-9, 1.0)
    rows = []
    diverged = _intervals(rng, s.divergence_rate, duration, (5.0, 20.0), n)
    for i in range(n):
        frame = np.minimum((stamps * fps).astype(int), frames - 1)
        true = xy[frame, i]
        noise = rng.normal(0, s.loc_noise[teams[i]], true.shape)
        reported = true + noise
        off = _active(diverged, i, stamps)
        if off.any():
            # A divergence episode: the estimate sits metres away (a flipped or lost pose).
            shift = rng.uniform(1.5, 4.0) * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
            reported[off] += shift
        pen = penalised[frame, i]
        if pen.any():  # outside the field the estimate drifts as a random walk
            reported[pen] += np.cumsum(rng.normal(0, 0.3, (pen.sum(), 2)), axis=0)
        if s.centre_team is not None and teams[i] == s.centre_team:
            centre = rng.random(len(stamps)) < 0.7
            reported[centre] = rng.normal(0, 0.05, (centre.sum(), 2))
        rows.append(np.column_stack([stamps, np.full(len(stamps), i), reported]))
    messages = np.vstack(rows)
    flagged = falls[rng.random(len(falls)) < s.fallen_flag_recall].copy()
    flagged[:, 1:] += rng.normal(0, 0.3, (len(flagged), 2))
    flagged[:, 2] = np.maximum(flagged[:, 2], flagged[:, 1] + 0.5)
    false = _intervals(rng, s.false_fallen_rate, duration, (1.0, 4.0), n)
    fallen = np.vstack([flagged, false])
    numbers = np.tile(np.arange(1, s.robots_per_team + 1), 2)
    return GameLog(teams, numbers, messages[:, 0], messages[:, 1], messages[:, 2:4], fallen, penalties)


def tracklet_truth(game: Game) -> np.ndarray:
    """The robot behind each tracklet by majority of its boxes matched to ground truth
    (IoU >= 0.5 in the box's frame); ``-1`` where no box matches (a false positive)."""
    from .metrics import majority_robots, match_boxes

    t = game.tracklets
    return majority_robots(t.tracklet, match_boxes(game), t.num_tracklets, game.log.num_robots)[0]
