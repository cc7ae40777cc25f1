"""The referee signals (thesis 3.2.1, RoboCup SPL 2023 in spirit) and their keyframed arm poses.

Fourteen classes: 0 is "undefined motion" (the referee moving without signalling), and
1–13 are signals. All but one come in mirrored pairs whose direction is the arm that is
the more extended (the team's side, seen from the referee); full time (11) has none. The
last pair is dynamic: a pushing motion with both arms, then a team pose like a kick-in;
12 and 13 share the pushing part and differ by the pose. The thesis names RoboCup's
gestures by event only; the poses here are ours, chosen to be as distinct as the real
ones are, and documented in ``docs/tutorials/referee.rst``.

A pose gives each arm the direction of its upper arm and of its forearm as
``(elevation, azimuth)`` in degrees in the referee's body frame: elevation 0 hangs down,
90 is horizontal, 180 points straight up; azimuth 0 is out to that arm's side, 90 is
forward, and -30 a little behind the side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Signal", "SIGNALS", "NUM_CLASSES", "GESTURES", "DIRECTIONS", "REST", "Pose",
           "gesture_of", "direction_of", "mirror_class", "STATIC_CLASSES", "DYNAMIC_CLASSES"]

# (upper elevation, upper azimuth, fore elevation, fore azimuth) per arm
Arm = tuple[float, float, float, float]
REST: Arm = (8.0, 5.0, 10.0, 20.0)  # hanging, slightly out and the forearm a little forward


@dataclass(frozen=True)
class Pose:
    """Both arms of one keyframe: the signalling ("team") arm and the other."""

    team: Arm
    other: Arm


@dataclass(frozen=True)
class Signal:
    """One class: its gesture, its direction (``"left"``/``"right"`` of the referee, or
    ``None``), and the pose it holds (for a dynamic signal, the pose after the motion)."""

    id: int
    name: str
    gesture: str
    direction: str | None
    pose: Pose | None
    dynamic: bool = False


_KICK_IN = Pose(team=(90, 0, 90, 0), other=REST)
_POSES = {
    "kick-in": _KICK_IN,
    "goal-kick": Pose(team=(90, 0, 90, 0), other=(90, 90, 90, 90)),       # side, other forward
    "corner-kick": Pose(team=(135, 0, 135, 0), other=REST),                 # up and out, 45°
    "goal": Pose(team=(170, 10, 175, 10), other=(60, 0, 120, 60)),         # up, other bent
    "pushing-free-kick": Pose(team=(90, 0, 175, 0), other=REST),           # side, forearm up
    "full-time": Pose(team=(160, 60, 150, 140), other=(160, 60, 150, 140)),  # crossed over head
}

_ORDER = ["kick-in", "goal-kick", "corner-kick", "goal", "pushing-free-kick"]
SIGNALS: list[Signal] = [Signal(0, "undefined motion", "undefined", None, None)]
for _k, _gesture in enumerate(_ORDER):
    for _j, _side in enumerate(("left", "right")):
        SIGNALS.append(Signal(1 + 2 * _k + _j, f"{_gesture} {_side}", _gesture, _side, _POSES[_gesture]))
SIGNALS.append(Signal(11, "full time", "full-time", None, _POSES["full-time"]))
SIGNALS.append(Signal(12, "player pushing left", "player-pushing", "left", _KICK_IN, dynamic=True))
SIGNALS.append(Signal(13, "player pushing right", "player-pushing", "right", _KICK_IN, dynamic=True))

NUM_CLASSES = len(SIGNALS)
GESTURES = sorted({s.gesture for s in SIGNALS}, key=[s.gesture for s in SIGNALS].index)
DIRECTIONS = ("none", "left", "right")
STATIC_CLASSES = tuple(s.id for s in SIGNALS if s.pose is not None and not s.dynamic)
DYNAMIC_CLASSES = tuple(s.id for s in SIGNALS if s.dynamic)

# The pushing motion of the dynamic pair: both forearms pushed forward and drawn back.
PUSH_OUT = Pose(team=(80, 90, 85, 90), other=(80, 90, 85, 90))
PUSH_IN = Pose(team=(45, 80, 110, 90), other=(45, 80, 110, 90))

_GESTURE_INDEX = np.array([GESTURES.index(s.gesture) for s in SIGNALS])
_DIRECTION_INDEX = np.array([DIRECTIONS.index(s.direction or "none") for s in SIGNALS])
_MIRROR = np.array([next((o.id for o in SIGNALS if o.gesture == s.gesture and o.direction != s.direction
                          and s.direction is not None), s.id) for s in SIGNALS])


def gesture_of(classes) -> np.ndarray:
    """The gesture index (into :data:`GESTURES`) of each class."""
    return _GESTURE_INDEX[np.asarray(classes, dtype=np.int64)]


def direction_of(classes) -> np.ndarray:
    """The direction index (into :data:`DIRECTIONS`) of each class."""
    return _DIRECTION_INDEX[np.asarray(classes, dtype=np.int64)]


def mirror_class(classes) -> np.ndarray:
    """The class of the mirrored signal (itself for classes without a direction).

    >>> mirror_class([1, 2, 11, 12]).tolist()
    [2, 1, 11, 13]
    """
    return _MIRROR[np.asarray(classes, dtype=np.int64)]
