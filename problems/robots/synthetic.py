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

from .game import MAX_GAME_FRAMES, TRACKERS, Camera, Game, GameLog, GroundTruth, Tracklets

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


def _covered(boxes: np.ndarray, depth: np.ndarray, occluders: np.ndarray, occluder_depth: np.ndarray) -> np.ndarray:
    """Share of each box covered by the nearer of ``occluders`` (the largest single cover)."""
    if not len(boxes) or not len(occluders):
        return np.zeros(len(boxes))
    x0 = np.maximum(boxes[:, None, 0], occluders[None, :, 0])
    x1 = np.minimum(boxes[:, None, 0] + boxes[:, None, 2], occluders[None, :, 0] + occluders[None, :, 2])
    y0 = np.maximum(boxes[:, None, 1], occluders[None, :, 1])
    y1 = np.minimum(boxes[:, None, 1] + boxes[:, None, 3], occluders[None, :, 1] + occluders[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    share = inter / (boxes[:, 2] * boxes[:, 3])[:, None]
    share[~(occluder_depth[None, :] < depth[:, None] - 1e-9)] = 0.0  # only nearer things cover
    return share.max(axis=1)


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
    half_x, half_y = 4.5, 3.0
    camera = Camera.looking_at([0.0, -8.0, 4.5], [0.0, 0.3, 0.0], focal=1150.0)
    duration = frames / fps
    times = np.arange(frames) / fps

    falls = _intervals(rng, s.fall_rate, duration, (2.0, 8.0), n)
    penalties = _intervals(rng, s.penalty_rate, duration, (30.0, 45.0), n)
    fallen = np.column_stack([_active(falls, i, times) for i in range(n)])
    penalised = np.column_stack([_active(penalties, i, times) for i in range(n)])

    # Motion: each robot walks towards its role position, which follows the ball; the two
    # nearest robots of each team go for the ball itself, so play clusters around it.
    side = np.where(teams == 0, -1.0, 1.0)
    roles = np.column_stack([side * rng.uniform(0.5, 3.5, n), rng.uniform(-2.2, 2.2, n)])
    roles[::s.robots_per_team] = np.column_stack([side[::s.robots_per_team] * 4.0, np.zeros(2)])  # keepers
    pos = np.column_stack([side * rng.uniform(0.5, 4.0, n), rng.uniform(-2.8, 2.8, n)])
    ball, ball_v = np.zeros(2), np.zeros(2)
    step = s.speed / fps
    xy = np.zeros((frames, n, 2))
    for f in range(frames):
        ball = np.clip(ball + ball_v / fps, [-half_x, -half_y], [half_x, half_y])
        ball_v *= 0.97
        target = roles * 0.6 + ball * np.array([0.4, 0.4])
        dist_ball = np.linalg.norm(pos - ball, axis=1)
        for team in (0, 1):
            mine = np.flatnonzero((teams == team) & ~penalised[f] & ~fallen[f])
            if len(mine):
                chasers = mine[np.argsort(dist_ball[mine])[:2]]
                target[chasers] = ball + rng.normal(0, 0.15, (len(chasers), 2))
        heading = target - pos
        norm = np.linalg.norm(heading, axis=1, keepdims=True)
        move = heading / np.maximum(norm, 1e-9) * np.minimum(norm, step)
        move *= (~fallen[f] & ~penalised[f])[:, None]
        pos = np.clip(pos + move + rng.normal(0, step * 0.2, (n, 2)), [-half_x, -half_y], [half_x, half_y])
        kicker = np.flatnonzero((dist_ball < 0.25) & ~fallen[f] & ~penalised[f])
        if len(kicker) and np.linalg.norm(ball_v) < 0.3 and rng.random() < 0.05:
            goal = np.array([-side[kicker[0]] * half_x, 0.0])  # kick roughly at the other goal
            direction = goal - ball + rng.normal(0, 2.0, 2)
            ball_v = direction / np.linalg.norm(direction) * rng.uniform(0.8, 2.0)
        for i in np.flatnonzero(penalised[f] & ~penalised[f - 1] if f else penalised[f]):
            pos[i] = [side[i] * rng.uniform(0.5, 2.0), -half_y * rng.choice([-1, 1])]  # re-enters at a sideline
        xy[f] = pos

    # Referees: slow walks along and across the field.
    ref = np.zeros((frames, s.referees, 2))
    for r in range(s.referees):
        p = np.array([rng.uniform(-half_x, half_x), rng.uniform(-half_y, half_y)])
        goal = p.copy()
        for f in range(frames):
            if np.linalg.norm(goal - p) < 0.1:
                goal = np.array([rng.uniform(-half_x - 0.5, half_x + 0.5), rng.uniform(-half_y - 0.5, half_y)])
            p = p + (goal - p) / max(np.linalg.norm(goal - p), 1e-9) * min(0.5 / fps, np.linalg.norm(goal - p))
            ref[f, r] = p

    # Images: boxes, occlusion, detection, annotation.
    gt_rows, det_rows = [], []
    active = np.full(n, -1)      # tracklet each robot is on now
    last_seen = np.full(n, -10)
    next_id = 0
    owner = []                   # true robot of each tracklet (-1: false positive)
    for f in range(frames):
        on = ~penalised[f]
        robots = np.flatnonzero(on)
        height = np.where(fallen[f, robots], FALLEN_HEIGHT, ROBOT_HEIGHT)
        width = np.where(fallen[f, robots], FALLEN_WIDTH, ROBOT_WIDTH)
        boxes = _boxes(camera, xy[f, robots], height, width)
        depth = camera.depth(np.column_stack([xy[f, robots], np.zeros(len(robots))]))
        ref_boxes = _boxes(camera, ref[f], REFEREE_HEIGHT, REFEREE_WIDTH)
        ref_depth = camera.depth(np.column_stack([ref[f], np.zeros(s.referees)]))
        covered = np.maximum(_covered(boxes, depth, boxes, depth), _covered(boxes, depth, ref_boxes, ref_depth))
        annotated = covered < 0.8
        detected = (covered < 0.4) & (rng.random(len(robots)) >= s.miss_rate)
        for k in np.flatnonzero(annotated):
            gt_rows.append((f, robots[k], *boxes[k]))
        crowded = covered > 0.25  # the tracker's conservative thresholds split tracks here
        for k in np.flatnonzero(detected):
            i = robots[k]
            fragment = rng.random() < (s.break_rate / fps + (0.04 if crowded[k] else 0.0))
            if active[i] < 0 or f - last_seen[i] > 2 or fragment:  # patience 1: one missed frame
                active[i], next_id = next_id, next_id + 1
                owner.append(i)
            last_seen[i] = f
            jitter = rng.normal(0, 0.03 * boxes[k, 3], 4) * np.array([1, 1, 0.5, 0.5])
            box = boxes[k] + jitter
            box[2:] = np.maximum(box[2:], 2.0)
            p_right = np.clip(rng.normal(s.jersey_accuracy, 0.15), 0.0, 1.0)
            prob = (p_right, 1 - p_right) if teams[i] == 0 else (1 - p_right, p_right)
            det_rows.append((f, active[i], *box, *prob))
        for i in range(n):
            if f - last_seen[i] > 2:
                active[i] = -1

    # False-positive tracklets: short, anywhere on the field (often at a referee's legs).
    count = rng.poisson(s.false_tracklet_rate * duration)
    for _ in range(count):
        start = rng.integers(0, frames)
        length = int(rng.integers(3, 45))
        at = ref[start, rng.integers(s.referees)] if s.referees and rng.random() < 0.5 else \
            np.array([rng.uniform(-half_x, half_x), rng.uniform(-half_y, half_y)])
        box = _boxes(camera, at[None], ROBOT_HEIGHT, ROBOT_WIDTH)[0]
        for f in range(start, min(start + length, frames)):
            b = box + rng.normal(0, 0.03 * box[3], 4) * np.array([1, 1, 0.3, 0.3])
            p = rng.uniform(0, 1)
            det_rows.append((f, next_id, *b, p, 1 - p))
        next_id += 1
        owner.append(-1)

    det = np.array(det_rows, dtype=np.float64).reshape(-1, 8)
    if s.tracker == "motion":  # forget the ids: the tracker links the frame's boxes itself
        det = det[np.argsort(det[:, 0], kind="stable")]
        det[:, 1] = track_boxes(det[:, 0], det[:, 2:6], iou_threshold=TRACKER_IOU, max_age=TRACKER_MAX_AGE)
    gt = np.array(gt_rows, dtype=np.float64).reshape(-1, 6)
    log = _log(rng, s, xy, teams, times, falls, penalties, penalised, fps)
    game = Game(Tracklets(det[:, 0], det[:, 1], det[:, 2:6], det[:, 6:8]), log, camera, fps, frames,
                (2 * half_x, 2 * half_y), GroundTruth(gt[:, 0], gt[:, 1], gt[:, 2:6]),
                name or f"synthetic-{seed}")
    return game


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
