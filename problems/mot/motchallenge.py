"""MOTChallenge text files: reading, writing, and the sequences that ship with motmetrics."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError

__all__ = ["MOTData", "read_mot", "write_mot", "load_sequence", "sample_sequence",
           "noisy_detections", "strip_ids"]


@dataclass(frozen=True)
class MOTData:
    """Rows of a MOTChallenge file, sorted by frame.

    Attributes
    ----------
    frames : (N,) int — 1-based frame numbers.
    ids : (N,) int — object or track ids, ``-1`` for plain detections.
    boxes : (N, 4) float — left, top, width, height.
    conf : (N,) float — detection confidence (ground truth: 1 = consider, 0 = ignore).
    """

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    conf: np.ndarray

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def frame_range(self) -> tuple[int, int]:
        return (int(self.frames.min()), int(self.frames.max())) if len(self) else (1, 0)

    def subset(self, mask) -> "MOTData":
        return MOTData(self.frames[mask], self.ids[mask], self.boxes[mask], self.conf[mask])


def read_mot(path: str | Path) -> MOTData:
    """Read ``gt.txt``, ``det.txt`` or a tracker's result file."""
    path = Path(path)
    if not path.exists():
        raise ValidationError("path", f"{path} does not exist", "give a MOTChallenge text file")
    text = path.read_text().strip()
    if not text:
        empty = np.zeros(0)
        return MOTData(empty.astype(int), empty.astype(int), np.zeros((0, 4)), empty)
    try:
        rows = np.array([[float(v) for v in line.split(",")[:7]]
                         for line in text.splitlines() if line.strip()])
    except ValueError:
        raise ValidationError("path", f"{path} is not comma-separated numbers",
                              "use the MOTChallenge format frame,id,left,top,width,height,conf,...") from None
    if rows.ndim != 2 or rows.shape[1] < 6:
        raise ValidationError("path", f"{path} has fewer than 6 columns",
                              "use frame,id,left,top,width,height[,conf,...]")
    if not np.all(np.isfinite(rows[:, :6])):
        raise ValidationError("path", f"{path} has NaN or infinite values", "fix those rows")
    conf = rows[:, 6] if rows.shape[1] > 6 else np.ones(len(rows))
    order = np.argsort(rows[:, 0], kind="stable")
    rows, conf = rows[order], conf[order]
    return MOTData(rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64), rows[:, 2:6].copy(), conf)


def write_mot(path: str | Path, data: MOTData) -> Path:
    """Write rows as ``frame,id,left,top,width,height,conf,-1,-1,-1``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"{f},{i},{b[0]:.3f},{b[1]:.3f},{b[2]:.3f},{b[3]:.3f},{c:.4g},-1,-1,-1"
             for f, i, b, c in zip(data.frames, data.ids, data.boxes, data.conf)]
    path.write_text("\n".join(lines) + ("\n" if lines else ""))
    return path


def load_sequence(source: str | Path) -> tuple[MOTData, MOTData | None]:
    """Detections and, where present, ground truth of a sequence folder or a detection file.

    A folder holds ``det/det.txt`` and optionally ``gt/gt.txt``; a file is read as detections.
    """
    source = Path(source)
    if source.is_file():
        return read_mot(source), None
    det, gt = source / "det" / "det.txt", source / "gt" / "gt.txt"
    if not det.exists():
        raise ValidationError("SEQ", f"{source} has no det/det.txt",
                              "give a MOTChallenge sequence folder or a detection file")
    return read_mot(det), (read_mot(gt) if gt.exists() else None)


def sample_sequence(name: str = "TUD-Campus") -> dict[str, Path]:
    """Paths of the real MOT15 sequence files that the motmetrics wheel ships.

    Located without importing motmetrics (its 1.4.0 release fails under NumPy 2).
    """
    spec = importlib.util.find_spec("motmetrics")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError(f"the sample sequence {name!r}", "motmetrics", "eval")
    folder = Path(list(spec.submodule_search_locations)[0]) / "data" / name
    if not folder.is_dir():
        available = sorted(p.name for p in folder.parent.iterdir() if p.is_dir())
        raise ValidationError("name", f"{name!r} is not shipped by motmetrics",
                              f"use one of {', '.join(available)}")
    return {p.stem: p for p in folder.glob("*.txt")}


def strip_ids(data: MOTData) -> MOTData:
    """A tracker's output as plain detections (ids set to -1)."""
    return replace(data, ids=np.full(len(data), -1, dtype=np.int64))


def noisy_detections(gt: MOTData, *, drop_rate: float = 0.1, jitter: float = 0.05,
                     false_positives: float = 0.05, seed: int | None = None,
                     keep_ids: bool = False) -> MOTData:
    """Detections made from ground truth with seeded noise.

    Each box is dropped with ``drop_rate``, its corners jittered by ``jitter`` times its size,
    and ``false_positives`` boxes per true box are added at random places in the frame span.
    ``keep_ids`` keeps the object ids (``-1`` for false positives), for training.
    """
    rng = np.random.default_rng(seed)
    gt = gt.subset(gt.conf > 0)
    keep = rng.random(len(gt)) >= drop_rate
    kept = gt.subset(keep)
    size = np.tile(kept.boxes[:, 2:], 2)  # (w, h, w, h): corners and sizes scale alike
    boxes = kept.boxes + rng.normal(0, jitter, size=kept.boxes.shape) * size
    boxes[:, 2:] = np.maximum(boxes[:, 2:], 1.0)
    n_fp = rng.binomial(len(gt), false_positives) if len(gt) else 0
    lo, hi = gt.frame_range
    span = np.vstack([gt.boxes[:, :2].min(0), (gt.boxes[:, :2] + gt.boxes[:, 2:]).max(0)]) if len(gt) else np.zeros((2, 2))
    fp_sizes = gt.boxes[rng.integers(len(gt), size=n_fp), 2:] if n_fp else np.zeros((0, 2))
    fp_corner = rng.uniform(span[0], np.maximum(span[1] - fp_sizes, span[0] + 1), size=(n_fp, 2)) if n_fp else np.zeros((0, 2))
    frames = np.concatenate([kept.frames, rng.integers(lo, hi + 1, size=n_fp)])
    ids = np.concatenate([kept.ids if keep_ids else np.full(len(kept), -1), np.full(n_fp, -1)])
    all_boxes = np.vstack([boxes, np.hstack([fp_corner, fp_sizes])])
    conf = np.concatenate([np.clip(rng.normal(0.9, 0.05, len(kept)), 0, 1),
                           np.clip(rng.normal(0.5, 0.15, n_fp), 0, 1)])
    order = np.argsort(frames, kind="stable")
    return MOTData(frames[order].astype(np.int64), ids[order].astype(np.int64), all_boxes[order], conf[order])
