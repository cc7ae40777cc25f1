"""A referee's body in 3D: COCO joints from limb lengths and arm angles, and the motion of
every signal from keyframes with a performer's style (tempo, amplitude, asymmetry, sway).

The body frame of a referee standing at ``position`` facing ``facing`` (a horizontal unit
vector): ``up`` is +z, ``left`` is ``up × facing``. An arm direction ``(elevation,
azimuth)`` is ``−cos(e)·up + sin(e)·(cos(a)·side + sin(a)·facing)`` where ``side`` is
``left`` for the left arm and ``−left`` for the right one (see :mod:`.signals`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .signals import PUSH_IN, PUSH_OUT, REST, SIGNALS, Pose

__all__ = ["JOINTS", "MIRRORED_JOINTS", "Performer", "arm_angles", "skeleton", "FPS", "SAMPLE_FRAMES"]

JOINTS = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
          "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip",
          "left_knee", "right_knee", "left_ankle", "right_ankle")
# Each joint's mirror image (left <-> right): a detector's swap, a mirrored signal.
MIRRORED_JOINTS = np.array([JOINTS.index(j.replace("left", "@").replace("right", "left").replace("@", "right"))
                            for j in JOINTS])
FPS = 15            # the robots' camera rate (thesis 3.2)
SAMPLE_FRAMES = 60  # one sample: 4 s


@dataclass(frozen=True)
class Performer:
    """One person's body and style.

    Attributes
    ----------
    height : float — metres.
    arm_ratio : float — arm length relative to the average for that height.
    tempo : float — speed of every motion (1: nominal).
    amplitude : float — how far an arm goes towards a pose (1: the pose itself).
    asymmetry : float — how much the other arm follows the signalling one (0: not at all).
    sway : float — side-to-side sway of the upper body, metres.
    tremor : float — degrees of slow random wander of every arm angle.
    """

    height: float = 1.75
    arm_ratio: float = 1.0
    tempo: float = 1.0
    amplitude: float = 1.0
    asymmetry: float = 0.0
    sway: float = 0.01
    tremor: float = 2.0

    @classmethod
    def sample(cls, rng: np.random.Generator, spread: float = 1.0) -> "Performer":
        """A random person; ``spread`` scales how far the style strays from nominal
        (0: canonical motions, 1: the people of the chroma-key sessions, more: unseen ones)."""
        s = float(spread)
        return cls(height=float(rng.uniform(1.55, 1.95)),
                   arm_ratio=float(np.clip(rng.normal(1.0, 0.04), 0.9, 1.1)),
                   tempo=float(np.exp(rng.normal(0.0, 0.18 * s))),
                   amplitude=float(np.clip(rng.normal(1.0, 0.08 * s), 0.7, 1.2)),
                   asymmetry=float(np.clip(abs(rng.normal(0.0, 0.12 * s)), 0.0, 0.45)),
                   sway=float(abs(rng.normal(0.01, 0.015 * s))),
                   tremor=float(2.0 + 3.0 * s * rng.random()))


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _pose_angles(pose: Pose, direction: str | None, performer: Performer) -> np.ndarray:
    """``(2, 4)`` angles of the left and right arm holding ``pose`` with the performer's
    amplitude and asymmetry; the team arm is the ``direction`` side (left when none)."""
    rest = np.asarray(REST, dtype=float)
    team = rest + performer.amplitude * (np.asarray(pose.team, dtype=float) - rest)
    other = np.asarray(pose.other, dtype=float)
    other = other + performer.asymmetry * (team - other)
    return np.stack([other, team]) if direction == "right" else np.stack([team, other])


def arm_angles(signal: int, performer: Performer, frames: int, rng: np.random.Generator, *,
               start: float | None = None) -> np.ndarray:
    """``(frames, 2, 4)`` arm angles (left, right) of one performance of class ``signal``.

    The arms rest until ``start`` seconds (random in 0.1–0.5 s by default), move to the
    signal's pose in 0.45 s (scaled by the tempo) and hold it; the dynamic signals push
    twice first. Class 0 is undefined motion: the arms wander between random positions.
    Every angle also wanders slowly by the performer's tremor.
    """
    t = np.arange(frames) / FPS
    start = float(rng.uniform(0.1, 0.5)) if start is None else float(start)
    rest = np.tile(np.asarray(REST, dtype=float), (2, 1))
    spec = SIGNALS[signal]
    keys: list[tuple[float, np.ndarray]] = [(0.0, rest), (start, rest)]
    move = 0.45 / performer.tempo
    if spec.pose is None:  # undefined: random positions, none held long
        when = start
        while when < t[-1] + 1.0:
            when += float(rng.uniform(0.5, 1.1)) / performer.tempo
            arms = np.column_stack([rng.uniform(0, 110, 2), rng.uniform(-20, 100, 2),
                                    rng.uniform(0, 150, 2), rng.uniform(-20, 120, 2)])
            keys.append((when, arms))
    else:
        when = start
        if spec.dynamic:  # two quick pushes (0.3 s each at nominal tempo), then the team pose
            out, back = (_pose_angles(p, spec.direction, performer) for p in (PUSH_OUT, PUSH_IN))
            push = 0.3 / performer.tempo
            for _ in range(2):
                keys += [(when + 0.5 * push, back), (when + push, out)]
                when += push
            keys.append((when + 0.5 * push, back))
            when += 0.5 * push
        keys.append((when + move, _pose_angles(spec.pose, spec.direction, performer)))
    times = np.array([k for k, _ in keys])
    values = np.stack([v for _, v in keys])
    index = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    span = np.maximum(times[index + 1] - times[index], 1e-9)
    w = _smoothstep((t - times[index]) / span)[:, None, None]
    angles = values[index] * (1 - w) + values[index + 1] * w
    angles[t >= times[-1]] = values[-1]
    wander = np.cumsum(rng.normal(0.0, 1.0, size=(frames, 2, 4)), axis=0)
    wander -= wander.mean(axis=0)
    scale = np.maximum(np.abs(wander).max(), 1e-9)
    return angles + performer.tremor * wander / scale


def _directions(elevation: np.ndarray, azimuth: np.ndarray, side: np.ndarray, facing: np.ndarray) -> np.ndarray:
    e, a = np.radians(elevation)[..., None], np.radians(azimuth)[..., None]
    up = np.array([0.0, 0.0, 1.0])
    return -np.cos(e) * up + np.sin(e) * (np.cos(a) * side + np.sin(a) * facing)


def skeleton(angles: np.ndarray, performer: Performer, *, position=(0.0, 0.0), facing=(0.0, 1.0),
             sway_phase: float = 0.0) -> np.ndarray:
    """``(frames, 17, 3)`` joint positions in metres (COCO order, :data:`JOINTS`) of a
    performer at ``position`` on the ground facing ``facing``, its arms at ``angles``."""
    frames = len(angles)
    h = performer.height
    f = np.array([facing[0], facing[1], 0.0], dtype=float)
    f /= np.linalg.norm(f)
    up = np.array([0.0, 0.0, 1.0])
    left = np.cross(up, f)
    ground = np.array([position[0], position[1], 0.0], dtype=float)
    t = np.arange(frames) / FPS
    shift = performer.sway * np.sin(2 * np.pi * 0.35 * t + sway_phase)[:, None] * left  # upper body
    points = np.zeros((frames, len(JOINTS), 3))

    def at(height, lateral=0.0, forward=0.0, upper=True):
        base = ground + height * h * up + lateral * h * left + forward * h * f
        return base + (shift * (height - 0.5) / 0.5 if upper else 0.0)

    for k, (lat, fwd, hgt) in {"nose": (0, 0.05, 0.93), "left_eye": (0.03, 0.04, 0.945),
                               "right_eye": (-0.03, 0.04, 0.945), "left_ear": (0.07, -0.01, 0.935),
                               "right_ear": (-0.07, -0.01, 0.935)}.items():
        points[:, JOINTS.index(k)] = at(hgt, lat, fwd)
    for side_name, sign in (("left", 1.0), ("right", -1.0)):
        points[:, JOINTS.index(f"{side_name}_hip")] = at(0.53, 0.10 * sign, upper=False)
        points[:, JOINTS.index(f"{side_name}_knee")] = at(0.28, 0.10 * sign, 0.01, upper=False)
        points[:, JOINTS.index(f"{side_name}_ankle")] = at(0.04, 0.10 * sign, upper=False)
        shoulder = at(0.82, 0.115 * sign)
        arm = angles[:, 0 if sign > 0 else 1]
        side = sign * left
        upper_arm = _directions(arm[:, 0], arm[:, 1], side, f) * 0.19 * h * performer.arm_ratio
        forearm = _directions(arm[:, 2], arm[:, 3], side, f) * 0.16 * h * performer.arm_ratio
        points[:, JOINTS.index(f"{side_name}_shoulder")] = shoulder
        points[:, JOINTS.index(f"{side_name}_elbow")] = shoulder + upper_arm
        points[:, JOINTS.index(f"{side_name}_wrist")] = shoulder + upper_arm + forearm
    return points
