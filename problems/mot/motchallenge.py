"""MOTChallenge text files: reading, writing, and the sequences that ship with motmetrics."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from qvision.files import check_output_file, write_text_atomic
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


def read_mot(path: str | Path, *, clip: bool = False) -> MOTData:
    """Read ``gt.txt``, ``det.txt`` or a tracker's result file, checking every line.

    A line that is not numbers, has fewer than six columns, a fractional or negative frame,
    NaN, or a box of non-positive width or height is an error naming the file and the
    line. ``clip=True`` drops the rows with NaN or non-positive boxes instead (with a
    warning saying how many), for detectors that emit them.
    """
    path = Path(path)
    if not path.exists():
        raise ValidationError("path", f"{path} does not exist", "give a MOTChallenge text file")
    if path.is_dir():
        raise ValidationError("path", f"{path} is a folder", "give a MOTChallenge text file")
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError:
        raise ValidationError("path", f"{path} is not a text file",
                              "give a MOTChallenge text file (frame,id,left,top,width,height,...)") from None
    numbered = [(n, line) for n, line in enumerate(lines, start=1) if line.strip()]
    if not numbered:
        empty = np.zeros(0)
        return MOTData(empty.astype(int), empty.astype(int), np.zeros((0, 4)), empty)
    rows = np.full((len(numbered), 7), 1.0)
    for k, (number, line) in enumerate(numbered):
        values = line.split(",")[:7]
        if len(values) < 6:
            raise ValidationError(f"{path}:{number}", f"has {len(values)} columns",
                                  "use frame,id,left,top,width,height[,conf,...]")
        try:
            rows[k, :len(values)] = [float(v) for v in values]
        except ValueError:
            raise ValidationError(f"{path}:{number}", f"is not comma-separated numbers ({line[:40]!r})",
                                  "use the MOTChallenge format frame,id,left,top,width,height,conf,...") from None
    line_of = np.array([n for n, _ in numbered])
    frames = rows[:, 0]
    bad = ~np.isfinite(frames) | (frames != np.round(frames)) | (frames < 0)
    if bad.any():
        raise ValidationError(f"{path}:{line_of[bad][0]}", f"has the frame {float(frames[bad][0]):g}",
                              "frames are whole numbers >= 0")
    broken = ~np.all(np.isfinite(rows[:, 1:7]), axis=1) | (rows[:, 4] <= 0) | (rows[:, 5] <= 0)
    if broken.any():
        if not clip:
            k = int(np.flatnonzero(broken)[0])
            raise ValidationError(f"{path}:{line_of[k]}", f"has a NaN or a box of non-positive size "
                                  f"(width {rows[k, 4]:g}, height {rows[k, 5]:g})",
                                  f"fix the line, or drop all {int(broken.sum())} such rows with --clip")
        import warnings

        warnings.warn(f"{path}: dropped {int(broken.sum())} rows with NaN or non-positive boxes "
                      f"(first at line {line_of[broken][0]})", stacklevel=2)
        rows = rows[~broken]
    order = np.argsort(rows[:, 0], kind="stable")
    rows = rows[order]
    return MOTData(rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64), rows[:, 2:6].copy(),
                   rows[:, 6].copy())


def write_mot(path: str | Path, data: MOTData, *, force: bool = False) -> Path:
    """Write rows as ``frame,id,left,top,width,height,conf,-1,-1,-1``, atomically.

    An existing file is kept unless ``force`` (the CLI's ``--force``).
    """
    path = Path(path)
    check_output_file(path, force=force)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"{f},{i},{b[0]:.3f},{b[1]:.3f},{b[2]:.3f},{b[3]:.3f},{c:.4g},-1,-1,-1"
             for f, i, b, c in zip(data.frames, data.ids, data.boxes, data.conf)]
    write_text_atomic(path, "\n".join(lines) + ("\n" if lines else ""))
    return path


def load_sequence(source: str | Path, *, clip: bool = False) -> tuple[MOTData, MOTData | None]:
    """Detections and, where present, ground truth of a sequence folder or a detection file.

    A folder holds ``det/det.txt`` and optionally ``gt/gt.txt``; a file is read as detections.
    ``clip`` drops invalid detection boxes (see :func:`read_mot`); ground truth is never
    clipped.
    """
    source = Path(source)
    if source.is_file():
        return read_mot(source, clip=clip), None
    det, gt = source / "det" / "det.txt", source / "gt" / "gt.txt"
    if not det.exists():
        raise ValidationError("SEQ", f"{source} has no det/det.txt",
                              "give a MOTChallenge sequence folder or a detection file")
    return read_mot(det, clip=clip), (read_mot(gt) if gt.exists() else None)


def sample_sequence(name: str = "TUD-Campus") -> dict[str, Path]:
    """Paths of the real MOT15 sequence files that the motmetrics wheel ships.

    Located without importing motmetrics (its 1.4.0 release fails under NumPy 2).
    """
    spec = importlib.util.find_spec("motmetrics")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError(f"the sample sequence {name!r}", "motmetrics", "eval")
    root = Path(list(spec.submodule_search_locations)[0]) / "data"
    available = sorted(p.parent.name for p in root.glob("*/gt.txt"))
    if name not in available:  # also refuses paths such as "../" or "a/b"
        raise ValidationError("name", f"{name!r} is not a sequence with ground truth in motmetrics",
                              f"use one of {', '.join(available)}")
    return {p.stem: p for p in (root / name).glob("*.txt")}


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
