"""Robots' cameras on the field and the keypoint detector that looks through them.

The field is the SPL's, 9 m × 6 m centred at the origin; the referee stands on the
sideline at ``REFEREE = (0, −3)`` facing the field (+y), as in thesis Fig. 3.4. A robot's
head camera (a NAO's: 640 × 480 pixels, 56.3° × 43.7°, about 0.5 m above the ground) is
turned towards the referee's chest. A view is *hard* by the thesis' rule when the camera
is closer than 1.5 m to the referee's sideline or sees the referee at more than 45° from
the front (3.2.5).

The detector model turns projected joints into what an on-robot keypoint detector gives:
pixel jitter that grows with distance, joints missed (more often the farther and the
smaller they are), left/right swaps (more often at oblique views), a confidence per
joint that falls with both, joints outside the image lost (truncation), and dropped frames.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .body import MIRRORED_JOINTS

__all__ = ["Camera", "DetectorSettings", "REFEREE", "FIELD", "IMAGE", "random_camera",
           "frontal_camera", "project", "detect", "viewpoint_features"]

REFEREE = np.array([0.0, -3.0])
FIELD = (9.0, 6.0)
IMAGE = (640, 480)
FOV = (56.3, 43.7)
HARD_SIDELINE = 1.5   # metres from the referee's sideline
HARD_ANGLE = 45.0     # degrees from the referee's front


@dataclass(frozen=True)
class Camera:
    """A robot's head camera: where it is, how high, and where it looks (yaw and pitch of
    its optical axis, degrees; yaw 90 looks along +y)."""

    x: float
    y: float
    height: float
    yaw: float
    pitch: float

    @property
    def distance(self) -> float:
        """Metres from the referee's feet (on the ground)."""
        return float(np.hypot(self.x - REFEREE[0], self.y - REFEREE[1]))

    @property
    def angle(self) -> float:
        """Degrees between the referee's front (+y) and the direction to the camera."""
        dx, dy = self.x - REFEREE[0], self.y - REFEREE[1]
        return float(np.degrees(np.arctan2(abs(dx), dy)))

    @property
    def hard(self) -> bool:
        """The thesis' rule: closer than 1.5 m to the referee's sideline, or beyond 45°."""
        return (self.y - REFEREE[1]) < HARD_SIDELINE or self.angle > HARD_ANGLE

    def rotation(self) -> np.ndarray:
        """World-to-camera rotation: rows are the camera's right, up and forward axes."""
        yaw, pitch = np.radians(self.yaw), np.radians(self.pitch)
        forward = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
        up = np.cross(right, forward)
        return np.stack([right, up, forward])


def _aimed(x: float, y: float, height: float, rng: np.random.Generator, aim_error: float) -> Camera:
    target = np.array([REFEREE[0], REFEREE[1], 1.05])
    d = target - np.array([x, y, height])
    yaw = np.degrees(np.arctan2(d[1], d[0])) + rng.normal(0, aim_error)
    pitch = np.degrees(np.arctan2(d[2], np.hypot(d[0], d[1]))) + rng.normal(0, aim_error)
    return Camera(float(x), float(y), float(height), float(yaw), float(pitch))


def random_camera(rng: np.random.Generator, *, aim_error: float = 2.0, min_distance: float = 0.8) -> Camera:
    """A robot anywhere on the field (at least ``min_distance`` from the referee), looking
    at the referee."""
    while True:
        x = rng.uniform(-FIELD[0] / 2, FIELD[0] / 2)
        y = rng.uniform(-FIELD[1] / 2, FIELD[1] / 2)
        if np.hypot(x - REFEREE[0], y - REFEREE[1]) >= min_distance:
            return _aimed(x, y, rng.uniform(0.45, 0.52), rng, aim_error)


def frontal_camera(rng: np.random.Generator, *, distance=(2.5, 3.5), aim_error: float = 1.0) -> Camera:
    """One robot right in front of the referee (the chroma-key front sessions)."""
    d, a = rng.uniform(*distance), np.radians(rng.uniform(-8, 8))
    return _aimed(REFEREE[0] + d * np.sin(a), REFEREE[1] + d * np.cos(a), rng.uniform(0.45, 0.52), rng, aim_error)


def project(points: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates ``(..., 2)`` of world points ``(..., 3)`` and whether each lies in
    the image (in front of the camera and inside the frame)."""
    rot = camera.rotation()
    local = (points - np.array([camera.x, camera.y, camera.height])) @ rot.T
    depth = local[..., 2]
    fx = IMAGE[0] / 2 / np.tan(np.radians(FOV[0] / 2))
    fy = IMAGE[1] / 2 / np.tan(np.radians(FOV[1] / 2))
    safe = np.where(depth > 0.05, depth, np.nan)
    u = IMAGE[0] / 2 + fx * local[..., 0] / safe
    v = IMAGE[1] / 2 - fy * local[..., 1] / safe
    pixels = np.stack([u, v], axis=-1)
    inside = (depth > 0.05) & (u >= 0) & (u < IMAGE[0]) & (v >= 0) & (v < IMAGE[1])
    return np.nan_to_num(pixels), inside


@dataclass(frozen=True)
class DetectorSettings:
    """A keypoint detector's errors (per joint and frame unless said).

    Attributes
    ----------
    jitter : float — pixel noise at 1 m; it grows with distance by ``jitter_growth``
        pixels per metre (a farther referee is smaller, so the same error weighs more).
    miss : float — chance a joint is missed at 1 m; ``miss_growth`` per metre beyond.
    swap : float — chance per frame that the left and right joints are swapped, times
        ``1 + 4 sin²(angle)``.
    drop : float — chance a frame is lost entirely (confidence 0 everywhere).
    confidence_noise : float — spread of the reported confidences.
    """

    jitter: float = 1.5
    jitter_growth: float = 0.6
    miss: float = 0.01
    miss_growth: float = 0.01
    swap: float = 0.005
    drop: float = 0.01
    confidence_noise: float = 0.06

    def harsher(self, factor: float) -> "DetectorSettings":
        """The same detector with every error ``factor`` times as large (confidence noise
        grows by its square root)."""
        return replace(self, jitter=self.jitter * factor, jitter_growth=self.jitter_growth * factor,
                       miss=self.miss * factor, miss_growth=self.miss_growth * factor,
                       swap=self.swap * factor, drop=self.drop * factor,
                       confidence_noise=self.confidence_noise * np.sqrt(factor))


def detect(points: np.ndarray, camera: Camera, settings: DetectorSettings,
           rng: np.random.Generator) -> np.ndarray:
    """What the detector gives for world joints ``(frames, 17, 3)`` seen by ``camera``:
    ``(frames, 17, 3)`` of pixel ``x``, ``y`` and confidence (0 where a joint is missed,
    outside the image, or its frame dropped; its coordinates are then 0)."""
    frames, joints, _ = points.shape
    pixels, inside = project(points, camera)
    distance = max(camera.distance, 0.5)
    swap_rate = settings.swap * (1 + 4 * np.sin(np.radians(camera.angle)) ** 2)
    swapped = rng.random(frames) < swap_rate
    pixels[swapped] = pixels[swapped][:, MIRRORED_JOINTS]
    inside[swapped] = inside[swapped][:, MIRRORED_JOINTS]
    sigma = settings.jitter + settings.jitter_growth * distance
    pixels = pixels + rng.normal(0.0, sigma, size=pixels.shape)
    small = np.isin(np.arange(joints), [1, 2, 3, 4, 9, 10])  # eyes, ears and wrists go first
    miss_rate = (settings.miss + settings.miss_growth * max(distance - 1.0, 0.0)) * np.where(small, 2.0, 1.0)
    found = inside & (rng.random((frames, joints)) >= miss_rate[None, :])
    found &= (rng.random(frames) >= settings.drop)[:, None]
    confidence = np.clip(0.92 - 0.02 * distance - 0.1 * small[None, :]
                         + rng.normal(0.0, settings.confidence_noise, size=(frames, joints)), 0.05, 1.0)
    out = np.zeros((frames, joints, 3))
    out[..., :2] = np.where(found[..., None], pixels, 0.0)
    out[..., 2] = np.where(found, confidence, 0.0)
    return out


def viewpoint_features(camera: Camera, keypoints: np.ndarray) -> np.ndarray:
    """``(distance m, angle / 90°, truncated share)`` of a view: what a robot knows of its
    own viewpoint (its pose on the field and how much of the referee it lost)."""
    lost = float((keypoints[..., 2] == 0).mean())
    return np.array([camera.distance, camera.angle / 90.0, lost])
