"""The four domains of the referee dataset (thesis 3.2), rebuilt on body keypoints.

=========== ======================================================================
domain      what it holds
=========== ======================================================================
synthetic   canonical motions (style spread 0.3) seen from robots anywhere on the
            field, each view labelled easy or hard by the thesis' rule
studio      nine performers, one robot right in front, no class 12 (the chroma-key
            front sessions followed the 2022 rules)
game        five performers, robots anywhere on the field
real        performers never used elsewhere, with a wider style (spread 1.4), and a
            harsher detector (every error 1.8 times as large); test only
=========== ======================================================================

Performers are numbered per domain from disjoint ranges (``PERFORMER_BASE``), so a split
by performer keeps the people of validation and test out of training. A sample is 60
frames (4 s at 15 fps) of one performer signalling one class, seen by one robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvision.errors import ValidationError

from .body import SAMPLE_FRAMES, Performer, arm_angles, skeleton
from .signals import NUM_CLASSES
from .views import (
    REFEREE,
    Camera,
    DetectorSettings,
    detect,
    frontal_camera,
    random_camera,
    viewpoint_features,
)

__all__ = ["DOMAINS", "DomainSettings", "RefereeSamples", "generate_domain", "PERFORMER_BASE"]

PERFORMER_BASE = {"synthetic": 0, "studio": 1000, "game": 2000, "real": 3000}
REST_SHARE = 0.4


@dataclass(frozen=True)
class DomainSettings:
    """How one domain is made."""

    performers: int
    spread: float
    cameras: str                     # "random" or "frontal"
    detector: DetectorSettings
    classes: tuple[int, ...] = tuple(range(NUM_CLASSES))
    views_per_session: int = 3       # robots filming each performance ("frontal": 1)


DOMAINS = {
    "synthetic": DomainSettings(performers=12, spread=0.3, cameras="random", detector=DetectorSettings()),
    "studio": DomainSettings(performers=9, spread=1.0, cameras="frontal", detector=DetectorSettings(),
                             classes=tuple(c for c in range(NUM_CLASSES) if c != 12), views_per_session=1),
    "game": DomainSettings(performers=5, spread=1.0, cameras="random", detector=DetectorSettings()),
    "real": DomainSettings(performers=6, spread=1.4, cameras="random", detector=DetectorSettings().harsher(1.8)),
}


@dataclass
class RefereeSamples:
    """Samples of one or more domains, one row each.

    Attributes
    ----------
    keypoints : (N, 60, 17, 3) float32 — pixel x, y and confidence per frame and joint.
    label : (N,) int — the signal class (:data:`~.signals.SIGNALS`).
    performer : (N,) int — who performed it (disjoint ranges per domain).
    domain : (N,) str
    hard : (N,) bool — the view is hard by the thesis' rule.
    viewpoint : (N, 3) — distance (m), angle (/90°), share of keypoints lost.
    camera : (N, 5) — x, y, height, yaw, pitch.
    """

    keypoints: np.ndarray
    label: np.ndarray
    performer: np.ndarray
    domain: np.ndarray
    hard: np.ndarray
    viewpoint: np.ndarray
    camera: np.ndarray
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.label)
        k = np.asarray(self.keypoints)
        if k.ndim != 4 or k.shape[0] != n or k.shape[2:] != (17, 3):
            raise ValidationError("keypoints", f"have shape {k.shape}, expected ({n}, frames, 17, 3)",
                                  "give one (frames, 17, 3) array of x, y, confidence per sample")
        if not np.all(np.isfinite(k)):
            raise ValidationError("keypoints", "contain NaN or infinite values",
                                  "mark a missing joint with confidence 0 and coordinates 0")
        label = np.asarray(self.label)
        if label.size and (label.min() < 0 or label.max() >= NUM_CLASSES):
            raise ValidationError("label", f"holds a class outside 0..{NUM_CLASSES - 1}", "use the signal ids")
        for name in ("performer", "domain", "hard", "viewpoint", "camera"):
            if len(getattr(self, name)) != n:
                raise ValidationError(name, f"has {len(getattr(self, name))} rows for {n} samples",
                                      "give one row per sample")

    def __len__(self) -> int:
        return len(self.label)

    def subset(self, mask) -> "RefereeSamples":
        """The rows where ``mask`` holds (a boolean mask or indices)."""
        return RefereeSamples(self.keypoints[mask], self.label[mask], self.performer[mask],
                              self.domain[mask], self.hard[mask], self.viewpoint[mask],
                              self.camera[mask], dict(self.info))

    @staticmethod
    def concatenate(parts: list["RefereeSamples"]) -> "RefereeSamples":
        if not parts:
            raise ValidationError("parts", "is empty", "give at least one set of samples")
        return RefereeSamples(*(np.concatenate([getattr(p, name) for p in parts])
                                for name in ("keypoints", "label", "performer", "domain", "hard",
                                             "viewpoint", "camera")))


def _camera_row(camera: Camera) -> list[float]:
    return [camera.x, camera.y, camera.height, camera.yaw, camera.pitch]


def generate_domain(domain: str, *, seed: int, repeats: int = 2, performers: int | None = None,
                    detector: DetectorSettings | None = None) -> RefereeSamples:
    """Every class of ``domain``'s list, ``repeats`` times per performer, each performance
    seen by the domain's robots (see :data:`DOMAINS`). Seeded: the same arguments give the
    same samples."""
    if domain not in DOMAINS:
        raise ValidationError("domain", f"is {domain!r}", f"use one of {', '.join(DOMAINS)}")
    if not isinstance(repeats, int) or repeats < 1:
        raise ValidationError("repeats", f"is {repeats!r}", "use a whole number >= 1")
    spec = DOMAINS[domain]
    rng = np.random.default_rng([seed, PERFORMER_BASE[domain]])
    people = [Performer.sample(rng, spec.spread) for _ in range(performers or spec.performers)]
    settings = detector or spec.detector
    rows: dict[str, list] = {k: [] for k in ("keypoints", "label", "performer", "hard", "viewpoint", "camera")}
    for who, person in enumerate(people):
        for _ in range(repeats):
            for label in spec.classes:
                views = [frontal_camera(rng)] if spec.cameras == "frontal" else [
                    random_camera(rng) for _ in range(spec.views_per_session)]
                facing = np.radians(rng.normal(90.0, 6.0))
                position = REFEREE + np.array([rng.normal(0, 0.15), 0.0])
                # "No signal" is also a referee standing still between signals, not only
                # one moving without meaning: 40 % of class 0 is rest.
                start = 1e9 if label == 0 and rng.random() < REST_SHARE else None
                joints = skeleton(arm_angles(label, person, SAMPLE_FRAMES, rng, start=start), person, position=position,
                                  facing=(np.cos(facing), np.sin(facing)), sway_phase=float(rng.uniform(0, 6.3)))
                for camera in views:
                    keypoints = detect(joints, camera, settings, rng)
                    rows["keypoints"].append(keypoints.astype(np.float32))
                    rows["label"].append(label)
                    rows["performer"].append(PERFORMER_BASE[domain] + who)
                    rows["hard"].append(camera.hard)
                    rows["viewpoint"].append(viewpoint_features(camera, keypoints))
                    rows["camera"].append(_camera_row(camera))
    n = len(rows["label"])
    return RefereeSamples(np.stack(rows["keypoints"]), np.array(rows["label"], dtype=np.int64),
                          np.array(rows["performer"], dtype=np.int64), np.array([domain] * n),
                          np.array(rows["hard"], dtype=bool), np.array(rows["viewpoint"]),
                          np.array(rows["camera"]), {"seed": seed, "repeats": repeats})
