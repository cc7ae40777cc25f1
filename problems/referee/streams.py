"""A referee's stream seen by several robots: signals separated by idle stretches, each
robot filming from its own place with its own detector errors and clock offset, and the
recogniser's class probabilities on sliding windows of every robot's view.

The referee rests (sway and tremor only) or, now and then, moves without signalling
(class 0, "undefined motion"); every few seconds a signal is performed and held for 3–5 s,
then the arms return to rest. The ground truth is one class per frame (0 outside signals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvision.errors import ValidationError

from .body import FPS, Performer, arm_angles, skeleton
from .generator import DOMAINS
from .recogniser import WINDOW, Recogniser, windows
from .signals import NUM_CLASSES, REST
from .views import (
    REFEREE,
    Camera,
    DetectorSettings,
    detect,
    random_camera,
    viewpoint_features,
)

__all__ = ["HOP", "RefereeStream", "StreamEvidence", "generate_stream", "observe", "step_truth"]

HOP = 5  # frames between the recogniser's windows (a third of a second)


@dataclass
class RefereeStream:
    """What happened (``labels``, one class per frame) and what each robot saw.

    Attributes
    ----------
    labels : (F,) int — the true class of every frame (0 outside signals).
    keypoints : (R, F, 17, 3) — every robot's detections, on its own clock.
    cameras : list of Camera
    offsets : (R,) int — each robot's clock offset in frames (unknown to the fusion).
    """

    labels: np.ndarray
    keypoints: np.ndarray
    cameras: list[Camera]
    offsets: np.ndarray

    @property
    def num_robots(self) -> int:
        return len(self.cameras)

    def viewpoints(self) -> np.ndarray:
        """``(R, 3)`` viewpoint features of every robot (:func:`~.views.viewpoint_features`)."""
        return np.stack([viewpoint_features(c, k) for c, k in zip(self.cameras, self.keypoints)])


def _rest_ramp(angles: np.ndarray, frames: int) -> np.ndarray:
    """The last pose of ``angles`` easing back to rest over ``frames`` frames."""
    w = np.linspace(0, 1, frames)[:, None, None]
    w = w * w * (3 - 2 * w)
    rest = np.tile(np.asarray(REST, dtype=float), (2, 1))
    return angles[-1] * (1 - w) + rest * w


def generate_stream(seed: int, *, robots: int = 5, seconds: float = 60.0, spread: float = 1.4,
                    detector: DetectorSettings | None = None, max_offset: int = 2,
                    classes=tuple(range(1, NUM_CLASSES))) -> RefereeStream:
    """A seeded stream of ``seconds`` with ``robots`` robots at random places; performer
    and detector as the ``real`` domain's by default (people and errors unseen in training)."""
    if not isinstance(robots, int) or robots < 1:
        raise ValidationError("robots", f"is {robots!r}", "use at least 1 robot")
    if not seconds >= 2 * WINDOW / FPS:
        raise ValidationError("seconds", f"is {seconds!r}", f"use at least {2 * WINDOW / FPS:g} s")
    rng = np.random.default_rng([seed, 7])
    person = Performer.sample(rng, spread)
    total = int(round(seconds * FPS))
    angles, labels = [], []
    while sum(len(a) for a in angles) < total:
        idle = int(rng.uniform(1.5, 4.0) * FPS)
        if rng.random() < 0.3:  # undefined motion instead of rest
            angles.append(arm_angles(0, person, idle, rng, start=0.0))
        else:
            angles.append(arm_angles(0, person, idle, rng, start=1e9))  # rest throughout
        labels.append(np.zeros(idle, dtype=np.int64))
        signal = int(rng.choice(classes))
        hold = int(rng.uniform(3.0, 5.0) * FPS)
        motion = arm_angles(signal, person, hold, rng, start=0.0)
        back = int(0.45 / person.tempo * FPS) + 1
        angles += [motion, _rest_ramp(motion, back)]
        labels += [np.full(hold, signal, dtype=np.int64), np.zeros(back, dtype=np.int64)]
    arms = np.concatenate(angles)[:total]
    truth = np.concatenate(labels)[:total]
    joints = skeleton(arms, person, position=REFEREE, facing=(0.0, 1.0), sway_phase=float(rng.uniform(0, 6.3)))
    settings = detector or DOMAINS["real"].detector
    cameras = [random_camera(rng) for _ in range(robots)]
    offsets = rng.integers(-max_offset, max_offset + 1, size=robots)
    seen = []
    for camera, offset in zip(cameras, offsets):
        shifted = np.roll(joints, -int(offset), axis=0)  # robot r's frame i shows time i + offset
        seen.append(detect(shifted, camera, settings, rng).astype(np.float32))
    return RefereeStream(truth, np.stack(seen), cameras, offsets)


def step_truth(labels: np.ndarray, hop: int = HOP) -> np.ndarray:
    """The class of each window step: the true class at the window's centre frame (what
    the window shows; a decision made when the window ends is ``WINDOW // 2`` frames late)."""
    labels = np.asarray(labels)
    centres = np.arange(WINDOW // 2, len(labels) - WINDOW // 2, hop)
    return labels[centres]


@dataclass
class StreamEvidence:
    """Per robot and window step, the recogniser's class probabilities ``(R, T, C)``, and
    the robots' viewpoint features ``(R, 3)``."""

    probabilities: np.ndarray
    viewpoints: np.ndarray


def observe(stream: RefereeStream, recogniser: Recogniser, hop: int = HOP) -> StreamEvidence:
    """Run the recogniser on every robot's sliding windows (every ``hop`` frames)."""
    frames = stream.keypoints.shape[1]
    starts = np.arange(0, frames - WINDOW + 1, hop)
    per_robot = []
    for keypoints in stream.keypoints:
        repeated = np.broadcast_to(keypoints, (len(starts),) + keypoints.shape)
        per_robot.append(recogniser.probabilities(windows(repeated, starts)))
    return StreamEvidence(np.stack(per_robot), stream.viewpoints())
