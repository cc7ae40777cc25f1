"""A recorded game: tracklets from the video, the Game Controller log, the camera.

On disk a game is a folder (see :func:`save_game` / :func:`load_game`)::

    game.json       {"fps": 30, "frames": 5000, "field": [9.0, 6.0], "camera": {...}}
    tracklets.csv   frame,id,x,y,w,h,conf,p_home,p_away   (MOTChallenge style, frames from 1)
    log.json        {"robots": [{"team": "home", "number": 1}, ...],
                     "messages": [[t, robot, x, y], ...],      # 1 Hz self-localisation
                     "fallen": [[robot, t_start, t_end], ...],
                     "penalties": [[robot, t_start, t_end], ...]}
    gt.csv          frame,robot,x,y,w,h   (optional ground truth, frames from 1)

Times in the log are seconds since frame 1 (frame ``f`` is at ``(f - 1) / fps``); robots
are numbered from 0 in the order of ``robots``; field coordinates are metres with the
origin at the centre spot, ``x`` along the long side.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qvision.errors import ValidationError
from qvision.files import (
    check_output_folder,
    read_json,
    read_text,
    staged_folder,
    write_text_atomic,
)

__all__ = ["Camera", "GameLog", "Tracklets", "GroundTruth", "Game", "load_game", "save_game",
           "boxes_csv", "TEAMS", "TRACKERS"]

TEAMS = ("home", "away")

# Frames a game may have: almost two hours at 30 fps (a real SPL game is 36,000).
MAX_GAME_FRAMES = 200_000
# How a synthetic game's boxes become tracklets (see GameSettings.tracker).
TRACKERS = ("pure", "motion")


def _finite(array, name: str, shape_tail=None) -> np.ndarray:
    out = np.asarray(array, dtype=np.float64)
    if shape_tail is not None and (out.ndim != 1 + len(shape_tail) or out.shape[1:] != shape_tail):
        raise ValidationError(name, f"has shape {out.shape}, expected (n, {', '.join(map(str, shape_tail))})",
                              "give one row per entry")
    if not np.all(np.isfinite(out)):
        raise ValidationError(name, "contains NaN or infinite values", "drop or repair those rows")
    return out


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: intrinsics ``matrix`` and the pose ``x_cam = rotation @ x_world +
    translation``. Boxes are expected undistorted (the thesis removes the lens distortion
    first, 5.2.2)."""

    matrix: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    image_size: tuple[int, int] = (1920, 1080)

    def __post_init__(self):
        for name, value, shape in (("camera.matrix", self.matrix, (3, 3)),
                                   ("camera.rotation", self.rotation, (3, 3)),
                                   ("camera.translation", self.translation, (3,))):
            array = np.asarray(value, dtype=np.float64)
            if array.shape != shape or not np.all(np.isfinite(array)):
                raise ValidationError(name, f"is not a finite {shape} array", "give the calibrated values")
            object.__setattr__(self, name.split(".")[1], array)
        if abs(np.linalg.det(self.rotation) - 1) > 1e-6:
            raise ValidationError("camera.rotation", "is not a rotation (det != 1)",
                                  "give an orthonormal matrix")
        if abs(np.linalg.det(self.ground_homography())) < 1e-12:
            raise ValidationError("camera", "sees the field plane edge-on",
                                  "check the pose: the camera must look down on the field")

    @classmethod
    def looking_at(cls, position, target, *, focal: float = 1100.0,
                   image_size: tuple[int, int] = (1920, 1080)) -> "Camera":
        """A camera at ``position`` (metres) pointed at ``target``, with square pixels."""
        position, target = np.asarray(position, float), np.asarray(target, float)
        forward = (target - position) / np.linalg.norm(target - position)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.vstack([right, down, forward])
        w, h = image_size
        matrix = np.array([[focal, 0, w / 2], [0, focal, h / 2], [0, 0, 1.0]])
        return cls(matrix, rotation, -rotation @ position, tuple(image_size))

    def project(self, points) -> np.ndarray:
        """Pixels ``(n, 2)`` of world points ``(n, 3)``."""
        cam = np.asarray(points, float) @ self.rotation.T + self.translation
        pix = cam @ self.matrix.T
        return pix[:, :2] / pix[:, 2:3]

    def depth(self, points) -> np.ndarray:
        """Distance along the optical axis of world points ``(n, 3)``."""
        return (np.asarray(points, float) @ self.rotation.T + self.translation)[:, 2]

    def ground_homography(self) -> np.ndarray:
        """``H`` mapping field points ``(x, y, 1)`` on the plane ``z = 0`` to pixels."""
        return self.matrix @ np.column_stack([self.rotation[:, 0], self.rotation[:, 1], self.translation])

    def to_field(self, pixels) -> np.ndarray:
        """Field coordinates ``(n, 2)`` of image points on the ground plane."""
        pixels = np.asarray(pixels, float)
        homogeneous = np.column_stack([pixels, np.ones(len(pixels))]) @ np.linalg.inv(self.ground_homography()).T
        return homogeneous[:, :2] / homogeneous[:, 2:3]

    def to_dict(self) -> dict:
        return {"matrix": self.matrix.tolist(), "rotation": self.rotation.tolist(),
                "translation": self.translation.tolist(), "image_size": list(self.image_size)}

    @classmethod
    def from_dict(cls, data: dict) -> "Camera":
        return cls(data["matrix"], data["rotation"], data["translation"], tuple(data.get("image_size", (1920, 1080))))


def _intervals(rows, num_robots: int, name: str) -> np.ndarray:
    """``(k, 3)`` rows ``(robot, start, end)``, checked."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 3) if np.size(rows) else np.zeros((0, 3))
    rows = _finite(rows, name, (3,))
    robots = rows[:, 0]
    if len(rows) and (np.any(robots != np.round(robots)) or robots.min() < 0 or robots.max() >= num_robots):
        raise ValidationError(name, f"names a robot outside 0..{num_robots - 1}",
                              "number robots from 0 in the order of the log's robots")
    if np.any(rows[:, 2] <= rows[:, 1]):
        k = int(np.flatnonzero(rows[:, 2] <= rows[:, 1])[0])
        raise ValidationError(name, f"row {k} ends at {rows[k, 2]:g} s, not after its start "
                              f"{rows[k, 1]:g} s", "give [robot, start, end] with end > start")
    return rows


@dataclass(frozen=True)
class GameLog:
    """The Game Controller log: robots, 1 Hz self-localisation, fallen events, penalties.

    Attributes
    ----------
    teams : (N,) int
        0 for the home team, 1 for the away team.
    numbers : (N,) int
        Jersey numbers.
    times, robots, positions : (K,), (K,), (K, 2)
        One self-localisation message per row.
    fallen, penalties : (k, 3)
        ``(robot, start, end)`` in seconds.
    """

    teams: np.ndarray
    numbers: np.ndarray
    times: np.ndarray
    robots: np.ndarray
    positions: np.ndarray
    fallen: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    penalties: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self):
        teams = np.asarray(self.teams)
        if teams.ndim != 1 or teams.size == 0:
            raise ValidationError("log.robots", "is empty", "list every robot of the game with its team")
        if teams.dtype.kind in "US":
            unknown = sorted(set(teams.tolist()) - set(TEAMS))
            if unknown:
                raise ValidationError("log.robots[].team", f"has unknown team {unknown[0]!r}",
                                      f"use one of {', '.join(TEAMS)}")
            teams = np.array([TEAMS.index(t) for t in teams.tolist()])
        elif not np.all(np.isin(teams, (0, 1))):
            raise ValidationError("log.robots[].team", f"has unknown team {teams[~np.isin(teams, (0, 1))][0]!r}",
                                  "use 0 (home) or 1 (away)")
        n = len(teams)
        object.__setattr__(self, "teams", teams.astype(np.int64))
        object.__setattr__(self, "numbers", np.asarray(self.numbers, dtype=np.int64).reshape(n))
        times = _finite(self.times, "log.messages[].t").reshape(-1)
        robots = np.asarray(self.robots, dtype=np.float64).reshape(-1)
        positions = _finite(self.positions, "log.messages[].x/y", (2,))
        if not len(times) == len(robots) == len(positions):
            raise ValidationError("log.messages", "have unequal numbers of times, robots and positions",
                                  "give [t, robot, x, y] per message")
        if len(robots) and (np.any(robots != np.round(robots)) or robots.min() < 0 or robots.max() >= n):
            raise ValidationError("log.messages[].robot", f"names a robot outside 0..{n - 1}",
                                  "number robots from 0 in the order of the log's robots")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "robots", robots.astype(np.int64))
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "fallen", _intervals(self.fallen, n, "log.fallen"))
        penalties = _intervals(self.penalties, n, "log.penalties")
        order = np.lexsort((penalties[:, 1], penalties[:, 0]))
        p = penalties[order]
        clash = (p[1:, 0] == p[:-1, 0]) & (p[1:, 1] < p[:-1, 2])
        if np.any(clash):
            k = int(np.flatnonzero(clash)[0])
            raise ValidationError("log.penalties", f"robot {int(p[k, 0])} has overlapping penalties "
                                  f"({p[k, 1]:g}–{p[k, 2]:g} s and {p[k + 1, 1]:g}–{p[k + 1, 2]:g} s)",
                                  "merge them into one interval")
        object.__setattr__(self, "penalties", penalties)

    @property
    def num_robots(self) -> int:
        return len(self.teams)

    def interpolate(self, robot: int, times) -> np.ndarray:
        """Self-localisation of ``robot`` linearly interpolated at ``times`` (eq. 5.4's
        τ̃_i(t)); held constant before the first and after the last message."""
        mine = self.robots == robot
        t, xy = self.times[mine], self.positions[mine]
        if not len(t):
            return np.full((len(np.atleast_1d(times)), 2), np.nan)
        order = np.argsort(t)
        t, xy = t[order], xy[order]
        return np.column_stack([np.interp(times, t, xy[:, 0]), np.interp(times, t, xy[:, 1])])

    def check_covers(self, duration: float, *, slack: float = 1.5) -> None:
        """Refuse a log whose messages do not span the video (clocks not synchronised)."""
        if not len(self.times):
            raise ValidationError("log.messages", "are empty", "give the robots' 1 Hz self-localisation")
        first, last = self.times.min(), self.times.max()
        if first > slack or last < duration - slack:
            raise ValidationError("log.messages[].t", f"cover {first:.1f}–{last:.1f} s but the video "
                                  f"runs 0–{duration:.1f} s", "synchronise the log's clock with the "
                                  "video (t = 0 at frame 1) or cut the video to the logged span")

    def to_dict(self) -> dict:
        return {"robots": [{"team": TEAMS[t], "number": int(n)} for t, n in zip(self.teams, self.numbers)],
                "messages": np.column_stack([self.times, self.robots, self.positions]).tolist(),
                "fallen": self.fallen.tolist(), "penalties": self.penalties.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> "GameLog":
        robots = data.get("robots") or []
        messages = np.asarray(data.get("messages", []), dtype=np.float64).reshape(-1, 4)
        return cls([r.get("team") for r in robots], [r.get("number", k + 1) for k, r in enumerate(robots)],
                   messages[:, 0], messages[:, 1], messages[:, 2:4], data.get("fallen", []),
                   data.get("penalties", []))


@dataclass(frozen=True)
class Tracklets:
    """Boxes of the short-term tracker: one row per box.

    Attributes
    ----------
    frame : (B,) int, from 0
    tracklet : (B,) int
        Tracklet id, ``0 .. M-1`` after :meth:`renumbered`.
    box : (B, 4)
        ``x, y, w, h`` in pixels (top-left corner, width, height).
    team_prob : (B, 2)
        Jersey classifier probabilities of home and away.
    """

    frame: np.ndarray
    tracklet: np.ndarray
    box: np.ndarray
    team_prob: np.ndarray

    def __post_init__(self):
        frame = np.asarray(self.frame, dtype=np.float64).reshape(-1)
        ids = np.asarray(self.tracklet, dtype=np.float64).reshape(-1)
        box = _finite(self.box, "tracklets.box", (4,))
        prob = _finite(self.team_prob, "tracklets.p_home/p_away", (2,))
        if not len(frame) == len(ids) == len(box) == len(prob):
            raise ValidationError("tracklets", "have columns of unequal length", "give one row per box")
        if not np.all(np.isfinite(frame)) or np.any(frame != np.round(frame)) or (len(frame) and frame.min() < 0):
            raise ValidationError("tracklets.frame", "holds a value that is not a frame number",
                                  "number frames from 1 on disk (0 in memory)")
        if not np.all(np.isfinite(ids)) or np.any(ids != np.round(ids)):
            raise ValidationError("tracklets.id", "holds a non-integer id", "give integer tracklet ids")
        if np.any(box[:, 2:] <= 0):
            raise ValidationError("tracklets.box", "has a box of zero or negative size",
                                  "drop the rows with w <= 0 or h <= 0")
        if np.any((prob < 0) | (prob > 1)):
            raise ValidationError("tracklets.p_home/p_away", "holds a probability outside [0, 1]",
                                  "give the classifier's probabilities")
        key = ids * (frame.max(initial=0) + 1) + frame
        if len(np.unique(key)) != len(key):
            raise ValidationError("tracklets", "give one tracklet two boxes in one frame",
                                  "keep one box per tracklet and frame")
        order = np.lexsort((frame, ids))
        _, dense = np.unique(ids[order], return_inverse=True)
        object.__setattr__(self, "frame", frame[order].astype(np.int64))
        object.__setattr__(self, "tracklet", dense.astype(np.int64))
        object.__setattr__(self, "box", box[order])
        object.__setattr__(self, "team_prob", prob[order])

    @property
    def num_tracklets(self) -> int:
        return int(self.tracklet.max(initial=-1)) + 1

    def bounds(self) -> np.ndarray:
        """Row ranges ``(M + 1,)``: tracklet ``j`` holds rows ``bounds[j]:bounds[j + 1]``."""
        return np.searchsorted(self.tracklet, np.arange(self.num_tracklets + 1))

    def frames_of(self) -> list[np.ndarray]:
        """Frame set ``T_j`` of every tracklet."""
        return np.split(self.frame, self.bounds()[1:-1])

    def foot_points(self) -> np.ndarray:
        """Midpoint of each box's lower side (the robot's feet, 5.2.3)."""
        return np.column_stack([self.box[:, 0] + self.box[:, 2] / 2, self.box[:, 1] + self.box[:, 3]])


@dataclass(frozen=True)
class GroundTruth:
    """Annotated boxes: frame (from 0), robot id, box ``x, y, w, h``."""

    frame: np.ndarray
    robot: np.ndarray
    box: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "frame", np.asarray(self.frame, dtype=np.int64).reshape(-1))
        object.__setattr__(self, "robot", np.asarray(self.robot, dtype=np.int64).reshape(-1))
        object.__setattr__(self, "box", _finite(self.box, "gt.box", (4,)))
        if not len(self.frame) == len(self.robot) == len(self.box):
            raise ValidationError("gt", "has columns of unequal length", "give one row per box")


@dataclass(frozen=True)
class Game:
    """One game: tracklets, log and camera, and the ground truth where it is known."""

    tracklets: Tracklets
    log: GameLog
    camera: Camera
    fps: float = 30.0
    num_frames: int | None = None
    field_size: tuple[float, float] = (9.0, 6.0)
    truth: GroundTruth | None = None
    name: str = "game"

    def __post_init__(self):
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ValidationError("fps", f"is {self.fps!r}", "give the video's frame rate")
        last = int(self.tracklets.frame.max(initial=-1)) + 1
        frames = last if self.num_frames is None else int(self.num_frames)
        if frames < last:
            raise ValidationError("frames", f"is {frames} but a tracklet has frame {last}",
                                  "give the video's length in frames")
        object.__setattr__(self, "num_frames", frames)
        self.log.check_covers(self.duration)

    @property
    def duration(self) -> float:
        return self.num_frames / self.fps

    def frame_time(self, frames) -> np.ndarray:
        return np.asarray(frames, dtype=np.float64) / self.fps


def _csv_rows(row_format: str, columns) -> str:
    """Rows of ``columns`` formatted by one ``%`` line format, in one operation (a game's
    70,000 rows formatted one by one took longer than generating them)."""
    table = np.column_stack([np.asarray(c, dtype=np.float64) for c in columns])
    return (row_format * len(table)) % tuple(table.ravel().tolist()) if len(table) else ""


def boxes_csv(frame, robot, box) -> str:
    """``frame,robot,x,y,w,h`` CSV text of labelled boxes (frames written from 1): the
    format of ``gt.csv`` and of ``qvision robots solve --out``."""
    box = np.asarray(box, dtype=np.float64).reshape(-1, 4)
    return "frame,robot,x,y,w,h\n" + _csv_rows("%d,%d,%.2f,%.2f,%.2f,%.2f\n",
                                                 [np.asarray(frame) + 1, robot, *box.T])


def save_game(game: Game, folder, *, force: bool = False) -> Path:
    """Write ``game`` in the folder format of this module; refuses a non-empty folder
    unless ``force``; each file is written atomically."""
    folder = Path(folder)
    check_output_folder(folder, force=force)
    meta = {"fps": game.fps, "frames": game.num_frames, "field": list(game.field_size),
            "name": game.name, "camera": game.camera.to_dict()}
    t = game.tracklets
    rows = np.column_stack([t.frame + 1, t.tracklet, t.box, np.ones(len(t.frame)), t.team_prob])
    with staged_folder(folder, force=force) as stage:  # a failure halfway leaves no half-written game
        write_text_atomic(stage / "game.json", json.dumps(meta, indent=1))
        write_text_atomic(stage / "log.json", json.dumps(game.log.to_dict()))
        write_text_atomic(stage / "tracklets.csv", "frame,id,x,y,w,h,conf,p_home,p_away\n" + _csv_rows(
            "%d,%d,%.2f,%.2f,%.2f,%.2f,%.3f,%.4f,%.4f\n", rows.T))
        if game.truth is not None:
            write_text_atomic(stage / "gt.csv", boxes_csv(game.truth.frame, game.truth.robot, game.truth.box))
    return folder


def _read_csv(path: Path, columns: int, name: str) -> np.ndarray:
    fix = "write it with the header and columns of the game format"
    text = read_text(path, name, fix)
    if not text.partition("\n")[2].strip():  # a header and no rows: numpy would warn, naming a StringIO
        return np.zeros((0, columns))
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise ValidationError(name, f"{path} is not numeric CSV ({error})", fix) from None
    if data.size == 0:
        return np.zeros((0, columns))
    if data.shape[1] < columns:
        raise ValidationError(name, f"{path} has {data.shape[1]} columns, expected {columns}", fix)
    if not np.isfinite(data[:, :columns]).all():
        row = int(np.flatnonzero(~np.isfinite(data[:, :columns]).all(axis=1))[0]) + 2
        raise ValidationError(f"{name}:{row}", "has a NaN or an infinite value", fix)
    frames = data[:, 0]
    bad = (frames < 1) | (frames != np.round(frames)) | (frames > MAX_GAME_FRAMES)
    if bad.any():
        row = int(np.argmax(bad)) + 2  # line numbers count the header
        raise ValidationError(f"{name}:{row}", f"has the frame {frames[row - 2]:g}",
                              f"frames are whole numbers from 1 to {MAX_GAME_FRAMES:,}")
    return data


def load_game(folder) -> Game:
    """Read a game folder written by :func:`save_game` (or by hand, in that format)."""
    folder = Path(folder)
    for required in ("game.json", "log.json", "tracklets.csv"):
        if not (folder / required).is_file():
            raise ValidationError("game", f"{folder} has no {required}",
                                  "give a game folder (qvision robots generate writes one)")
    fix = "rewrite it in the documented format (qvision robots generate writes one)"
    meta = read_json(folder / "game.json", "game.json", fix)
    log = read_json(folder / "log.json", "log.json", fix)
    for name, document in (("game.json", meta), ("log.json", log)):
        if not isinstance(document, dict):
            raise ValidationError(name, f"{folder / name} holds a {type(document).__name__}, not an object", fix)
    rows = _read_csv(folder / "tracklets.csv", 9, "tracklets.csv")
    tracklets = Tracklets(rows[:, 0] - 1, rows[:, 1], rows[:, 2:6], rows[:, 7:9])
    truth = None
    if (folder / "gt.csv").is_file():
        gt = _read_csv(folder / "gt.csv", 6, "gt.csv")
        truth = GroundTruth(gt[:, 0] - 1, gt[:, 1], gt[:, 2:6])
    try:
        camera = Camera.from_dict(meta["camera"])
        return Game(tracklets, GameLog.from_dict(log), camera, float(meta.get("fps", 30.0)),
                    meta.get("frames"), tuple(meta.get("field", (9.0, 6.0))), truth,
                    meta.get("name", folder.name))
    except (KeyError, TypeError) as error:
        raise ValidationError("game.json", f"lacks or misstates {error}",
                              "write it in the documented format") from None
