"""How detectors fail: seeded detections made from ground truth under named conditions.

Real detectors differ from :func:`~.motchallenge.noisy_detections` (independent drops,
confident true boxes, false positives anywhere) in ways a tracker must not lean on: they
lose a person for a stretch when occluded, give every box the same score or none, put
false positives beside people and fire twice on one person. :class:`DetectorConditions`
names one such detector; :func:`degrade` applies it to ground truth; :data:`DEVELOPMENT_MATRIX`
is the set of conditions the tracker's models and defaults are chosen on (always on the
whole matrix: its mean and its worst cell), and :func:`random_conditions` draws conditions
for training.

Development sources are TUD-Campus and the synthetic walkers only (:func:`development_sources`);
TUD-Stadtmitte stays held out.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from qvision.errors import ValidationError

from .features import box_iou, occluded
from .motchallenge import MOTData

__all__ = ["DetectorConditions", "degrade", "DEVELOPMENT_MATRIX", "random_conditions",
           "clean_walkers", "development_sources", "MISS_MODELS", "CONFIDENCE_MODELS",
           "FALSE_POSITIVE_MODELS"]

MISS_MODELS = ("independent", "bursts", "both")
CONFIDENCE_MODELS = ("informative", "constant", "missing", "miscalibrated")
FALSE_POSITIVE_MODELS = ("uniform", "near", "duplicates", "mixed")


@dataclass(frozen=True)
class DetectorConditions:
    """One detector's failure modes.

    Parameters
    ----------
    miss : {"independent", "bursts", "both"}
        Boxes missed frame by frame with ``miss_rate``, in occlusion bursts (each person
        loses ``bursts`` runs of ``burst_length`` frames per 100 frames they are seen), or both.
    miss_rate : float
        Share of boxes missed independently (``"independent"``, ``"both"``).
    bursts : float
        Bursts per person per 100 frames (``"bursts"``, ``"both"``).
    burst_length : (int, int)
        Shortest and longest burst, in frames.
    confidence : {"informative", "constant", "missing", "miscalibrated"}
        Scores: true boxes ≈ 0.85 and false ones ≈ 0.5; all ``constant_value``; all −1
        (MOTChallenge's "no score"); or overlapping, false positives slightly higher.
    constant_value : float
        The score of every box under ``"constant"``.
    false_positives : {"uniform", "near", "duplicates", "mixed"}
        Where false boxes appear: anywhere in the scene, beside a person (0.5–1.5 widths
        away, their size), as a second box on a detected person (IoU 0.3–0.7), or a third
        of each.
    false_positive_rate : float
        False boxes per true box.
    jitter : float
        Corner noise, as a share of the box size.
    size_bias : float
        Every detected box scaled about its centre by ``1 + size_bias`` (a detector that
        draws boxes too large or too tight).
    occlusion : float
        A box is missed while a nearer person's box (lower feet: the camera looks down on
        the scene) covers more than this share of it; 1 turns occlusion off.
    """

    miss: str = "independent"
    miss_rate: float = 0.1
    bursts: float = 1.0
    burst_length: tuple[int, int] = (3, 30)
    confidence: str = "informative"
    constant_value: float = 1.0
    false_positives: str = "uniform"
    false_positive_rate: float = 0.05
    jitter: float = 0.05
    size_bias: float = 0.0
    occlusion: float = 1.0

    def __post_init__(self) -> None:
        for name, allowed in (("miss", MISS_MODELS), ("confidence", CONFIDENCE_MODELS),
                              ("false_positives", FALSE_POSITIVE_MODELS)):
            if getattr(self, name) not in allowed:
                raise ValidationError(name, f"is {getattr(self, name)!r}", f"use one of: {', '.join(allowed)}")
        for name, low, high in (("miss_rate", 0, 0.95), ("bursts", 0, 100), ("false_positive_rate", 0, 10),
                                ("jitter", 0, 1), ("size_bias", -0.9, 10), ("constant_value", 0, 1),
                                ("occlusion", 0, 1)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and low <= value <= high):
                raise ValidationError(name, f"is {value!r}", f"use a number in [{low}, {high}]")
        shortest, longest = self.burst_length
        if not 1 <= shortest <= longest:
            raise ValidationError("burst_length", f"is {self.burst_length!r}",
                                  "give (shortest, longest) with 1 <= shortest <= longest")

    def describe(self) -> str:
        """The conditions in a few words, for tables."""
        miss = {"independent": f"{self.miss_rate:.0%} missed",
                "bursts": f"bursts {self.burst_length[0]}–{self.burst_length[1]} frames",
                "both": f"{self.miss_rate:.0%} missed + bursts"}[self.miss]
        conf = {"constant": f"confidence {self.constant_value:g}", "missing": "no confidence",
                "informative": "informative confidence", "miscalibrated": "mis-calibrated confidence"}
        size = f", size {self.size_bias:+.0%}" if self.size_bias else ""
        hidden = f", hidden when {self.occlusion:.0%} covered" if self.occlusion < 1 else ""
        return (f"{miss}, {conf[self.confidence]}, {self.false_positive_rate:.0%} FP "
                f"{self.false_positives}, jitter {self.jitter:.0%}{size}{hidden}")

    def as_dict(self) -> dict:
        return asdict(self)


def _missed(gt: MOTData, conditions: DetectorConditions, rng: np.random.Generator) -> np.ndarray:
    """Mask of the ground-truth boxes the detector misses."""
    missed = np.zeros(len(gt), dtype=bool)
    if conditions.miss in ("independent", "both"):
        missed |= rng.random(len(gt)) < conditions.miss_rate
    if conditions.miss in ("bursts", "both") and conditions.bursts > 0:
        shortest, longest = conditions.burst_length
        for person in np.unique(gt.ids):
            rows = np.flatnonzero(gt.ids == person)
            first, last = gt.frames[rows].min(), gt.frames[rows].max()
            for _ in range(rng.poisson(conditions.bursts * len(rows) / 100)):
                start = rng.integers(first, last + 1)
                stop = start + rng.integers(shortest, longest + 1)
                missed[rows[(gt.frames[rows] >= start) & (gt.frames[rows] < stop)]] = True
    if conditions.occlusion < 1:
        missed |= occluded(gt.frames, gt.boxes, conditions.occlusion)
    return missed


def _false_boxes(gt: MOTData, detected: np.ndarray, boxes: np.ndarray, count: int, kind: str,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` false boxes of ``kind`` and their frames."""
    if count == 0 or not len(gt):
        return np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
    if kind == "uniform":
        low = gt.boxes[:, :2].min(0)
        high = (gt.boxes[:, :2] + gt.boxes[:, 2:]).max(0)
        size = gt.boxes[rng.integers(len(gt), size=count), 2:]
        corner = rng.uniform(low, np.maximum(high - size, low + 1), size=(count, 2))
        return np.hstack([corner, size]), rng.integers(gt.frames.min(), gt.frames.max() + 1, size=count)
    if kind == "near":  # beside someone, missed or not: clutter where people are
        anchor = rng.integers(len(gt), size=count)
        base = gt.boxes[anchor]
        side = rng.choice([-1.0, 1.0], size=count) * rng.uniform(0.5, 1.5, count)
        shift = np.column_stack([side * base[:, 2], rng.normal(0, 0.15, count) * base[:, 3]])
        scale = rng.uniform(0.7, 1.3, (count, 1))
        centre = base[:, :2] + base[:, 2:] / 2 + shift
        size = base[:, 2:] * scale
        return np.hstack([centre - size / 2, size]), gt.frames[anchor]
    # duplicates: a second box on a person the detector did see (IoU about 0.3-0.7)
    seen = np.flatnonzero(detected)
    if not len(seen):
        return np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
    pick = seen[rng.integers(len(seen), size=count)]
    base = boxes[pick]
    scale = rng.uniform(0.75, 1.25, (count, 2))
    shift = rng.uniform(-0.25, 0.25, (count, 2)) * base[:, 2:]
    centre = base[:, :2] + base[:, 2:] / 2 + shift
    size = base[:, 2:] * scale
    out = np.hstack([centre - size / 2, size])
    overlap = box_iou(out, base)
    keep = (overlap > 0.3) & (overlap < 0.8)
    return out[keep], gt.frames[pick][keep]


def _scores(conditions: DetectorConditions, true: int, false: int,
            rng: np.random.Generator) -> np.ndarray:
    if conditions.confidence == "informative":
        parts = rng.normal(0.85, 0.08, true), rng.normal(0.5, 0.15, false)
    elif conditions.confidence == "miscalibrated":  # no separation; false boxes a bit higher
        parts = rng.normal(0.6, 0.2, true), rng.normal(0.65, 0.2, false)
    elif conditions.confidence == "constant":
        return np.full(true + false, float(conditions.constant_value))
    else:
        return np.full(true + false, -1.0)
    return np.clip(np.concatenate(parts), 0.01, 1.0)


def degrade(gt: MOTData, conditions: DetectorConditions = DetectorConditions(), *,
            seed: int | None = None, keep_ids: bool = False) -> MOTData:
    """Detections of ``gt`` by a detector with ``conditions``, seeded.

    Rows of ``gt`` with a confidence of 0 (MOTChallenge's "ignore") are left out. False
    boxes get id −1; ``keep_ids`` keeps the true boxes' ids (for training), else every id
    is −1, as a detector's output.

    >>> gt = MOTData(np.repeat(np.arange(1, 51), 2), np.tile([0, 1], 50),
    ...              np.tile([[10.0, 10, 20, 50], [100, 10, 20, 50]], (50, 1)), np.ones(100))
    >>> dets = degrade(gt, DetectorConditions(miss_rate=0.5, false_positive_rate=0,
    ...                                       confidence="constant"), seed=0)
    >>> 30 < len(dets) < 70, set(dets.conf.tolist()), set(dets.ids.tolist())
    (True, {1.0}, {-1})
    """
    if not isinstance(conditions, DetectorConditions):
        raise ValidationError("conditions", f"is a {type(conditions).__name__}",
                              "give a DetectorConditions")
    rng = np.random.default_rng(seed)
    gt = gt.subset(gt.conf != 0)
    detected = ~_missed(gt, conditions, rng)
    size = np.tile(gt.boxes[:, 2:], 2)  # (w, h, w, h): corners and sizes scale alike
    boxes = gt.boxes + rng.normal(0, conditions.jitter, gt.boxes.shape) * size
    if conditions.size_bias:
        centre = boxes[:, :2] + boxes[:, 2:] / 2
        boxes[:, 2:] *= 1 + conditions.size_bias
        boxes[:, :2] = centre - boxes[:, 2:] / 2
    boxes[:, 2:] = np.maximum(boxes[:, 2:], 1.0)
    count = rng.binomial(int(detected.sum()), min(conditions.false_positive_rate, 1.0))
    count += rng.poisson(max(conditions.false_positive_rate - 1.0, 0) * detected.sum())
    kinds = (["uniform", "near", "duplicates"] if conditions.false_positives == "mixed"
             else [conditions.false_positives])
    shares = rng.multinomial(count, np.full(len(kinds), 1 / len(kinds)))
    made = [_false_boxes(gt, detected, boxes, int(k), kind, rng) for kind, k in zip(kinds, shares)]
    false_boxes = np.vstack([m[0] for m in made])
    false_frames = np.concatenate([m[1] for m in made]).astype(np.int64)
    false_boxes[:, 2:] = np.maximum(false_boxes[:, 2:], 1.0)
    true = np.flatnonzero(detected)
    frames = np.concatenate([gt.frames[true], false_frames])
    ids = np.concatenate([gt.ids[true] if keep_ids else np.full(len(true), -1),
                          np.full(len(false_frames), -1)])
    conf = _scores(conditions, len(true), len(false_frames), rng)
    order = np.argsort(frames, kind="stable")
    return MOTData(frames[order].astype(np.int64), ids[order].astype(np.int64),
                   np.vstack([boxes[true], false_boxes])[order], conf[order])


# The cells tracking is developed on: a base detector, each failure alone, and mixtures of
# the kind real detectors are. Values span the ranges the issue names (misses 5-40 %,
# bursts of 3-30 frames, jitter 2-10 %).
_BASE = DetectorConditions()
DEVELOPMENT_MATRIX: dict[str, DetectorConditions] = {
    "base": _BASE,
    "miss 5%": replace(_BASE, miss_rate=0.05),
    "miss 25%": replace(_BASE, miss_rate=0.25),
    "miss 40%": replace(_BASE, miss_rate=0.4),
    "bursts": replace(_BASE, miss="bursts", bursts=3.0),
    "miss 20% + bursts": replace(_BASE, miss="both", miss_rate=0.2, bursts=2.0),
    "confidence constant 1": replace(_BASE, confidence="constant", constant_value=1.0),
    "confidence constant 0.5": replace(_BASE, confidence="constant", constant_value=0.5),
    "confidence missing": replace(_BASE, confidence="missing"),
    "confidence mis-calibrated": replace(_BASE, confidence="miscalibrated"),
    "FP near people 15%": replace(_BASE, false_positives="near", false_positive_rate=0.15),
    "FP duplicates 15%": replace(_BASE, false_positives="duplicates", false_positive_rate=0.15),
    "jitter 2%": replace(_BASE, jitter=0.02),
    "jitter 10%": replace(_BASE, jitter=0.10),
    "boxes 20% large": replace(_BASE, size_bias=0.2),
    "boxes 20% tight": replace(_BASE, size_bias=-0.2),
    "misses 35%, constant, FP near": replace(_BASE, miss_rate=0.35, confidence="constant",
                                             false_positives="near", false_positive_rate=0.1,
                                             jitter=0.03),
    "bursts, no confidence, FP mixed": replace(_BASE, miss="both", miss_rate=0.15, bursts=2.0,
                                               confidence="missing", false_positives="mixed",
                                               false_positive_rate=0.15, jitter=0.07),
    "occlusion 50%": replace(_BASE, occlusion=0.5),
    "occlusion 30%, miss 20%": replace(_BASE, occlusion=0.3, miss_rate=0.2),
    "everything": replace(_BASE, miss="both", miss_rate=0.3, bursts=2.0, confidence="miscalibrated",
                          false_positives="mixed", false_positive_rate=0.2, jitter=0.08,
                          size_bias=0.15, occlusion=0.5),
}


def random_conditions(rng: np.random.Generator) -> DetectorConditions:
    """Conditions drawn over the matrix's ranges (training data for the similarities)."""
    confidence = str(rng.choice(CONFIDENCE_MODELS))
    return DetectorConditions(
        miss=str(rng.choice(MISS_MODELS)), miss_rate=float(rng.uniform(0.0, 0.45)),
        bursts=float(rng.uniform(0.5, 4.0)), confidence=confidence,
        constant_value=float(rng.choice([1.0, 0.9, 0.5, float(rng.uniform(0.1, 1))])),
        false_positives=str(rng.choice(FALSE_POSITIVE_MODELS)),
        false_positive_rate=float(rng.uniform(0.0, 0.25)), jitter=float(rng.uniform(0.01, 0.1)),
        size_bias=float(rng.choice([0.0, rng.uniform(-0.25, 0.25)])),
        occlusion=float(rng.choice([1.0, rng.uniform(0.3, 0.8)])))


def clean_walkers(seed: int, frames: int = 150, people: int = 10, speed: float = 0.006,
                  paths: int = 0, groups: float = 0.0) -> MOTData:
    """Ground truth of a synthetic walker sequence: every box of every person, occluded or
    not, exact (as MOTChallenge ground truth is), confidence 1."""
    from .walkers import walker_sequence

    data = walker_sequence(frames=frames, people=people, speed=speed, drop_rate=0.0, stretches=0.0, jitter=0.0,
                           false_positives=0.0, occlusion=1.0, paths=paths, groups=groups, seed=seed)
    return MOTData(data.frames, data.ids + 1, data.boxes, np.ones(len(data)))


def development_sources() -> dict[str, MOTData]:
    """Ground truth the matrix is applied to: TUD-Campus and five walker sequences (seeds
    7100-7104, used for nothing else; the third a slow, dense crowd whose people cross, the
    fourth a two-way pavement where people of one size pass head on, the fifth people who
    walk in groups, side by side, their boxes overlapping as long as both are seen)."""
    from .motchallenge import read_mot, sample_sequence

    return {"TUD-Campus": read_mot(sample_sequence("TUD-Campus")["gt"]),
            "walkers 7100": clean_walkers(7100), "walkers 7101": clean_walkers(7101, people=14),
            "walkers 7102": clean_walkers(7102, people=20, speed=0.004),
            "walkers 7103 (pavement)": clean_walkers(7103, frames=180, people=12, speed=0.005, paths=2),
            "walkers 7104 (groups)": clean_walkers(7104, people=12, groups=0.3)}
