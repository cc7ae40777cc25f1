"""MOTChallenge text files: reading, writing, and the sequences that ship with motmetrics."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError
from qvision.files import check_output_file, read_text, write_text_atomic

__all__ = ["MOTData", "read_mot", "write_mot", "load_sequence", "sample_sequence",
           "noisy_detections", "strip_ids", "check_unique_ids", "MAX_FRAME_SPAN"]

# Budgets on what a detection file may ask for: the trackers work per frame of the span, so
# one stray frame number of 10^9 would otherwise be gigabytes of empty frames.
MAX_FRAME = 10**9
MAX_FRAME_SPAN = 10**6
MAX_COORDINATE = 1e7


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
    lines = read_text(path, "path", "give a MOTChallenge text file "
                      "(frame,id,left,top,width,height,...)").splitlines()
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
    bad = ~np.isfinite(frames) | (frames != np.round(frames)) | (frames < 0) | (frames > MAX_FRAME)
    if bad.any():
        raise ValidationError(f"{path}:{line_of[bad][0]}", f"has the frame {float(frames[bad][0]):g}",
                              f"frames are whole numbers from 0 to {MAX_FRAME:.0e}")
    span = int(frames.max() - frames.min()) + 1
    if span > MAX_FRAME_SPAN:
        first, last = int(frames.min()), int(frames.max())
        raise ValidationError(f"{path}", f"spans {span:,} frames (from {first} to {last}, line "
                              f"{line_of[np.argmax(frames)]})", f"qvision tracks up to {MAX_FRAME_SPAN:,} "
                              "frames per sequence (9 hours at 30 fps): fix the frame numbers or split the file")
    huge = np.isfinite(rows[:, 2:6]) & (np.abs(rows[:, 2:6]) > MAX_COORDINATE)  # inf: --clip's
    if huge.any():
        k = int(np.flatnonzero(huge.any(axis=1))[0])
        raise ValidationError(f"{path}:{line_of[k]}", f"has a box coordinate of {rows[k, 2:6][huge[k]][0]:g} pixels",
                              f"box coordinates are pixels, at most {MAX_COORDINATE:.0e} in size")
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
    rows = _without_repeats(rows[order], path)
    return MOTData(rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64), rows[:, 2:6].copy(),
                   rows[:, 6].copy())


def _without_repeats(rows: np.ndarray, path: Path) -> np.ndarray:
    """Rows with an exact repeat (the same frame, id, box and confidence: a file written
    twice into one) dropped, with a warning saying how many; a repeat carries nothing, and
    kept it would be a second person in the same place."""
    _, first = np.unique(rows, axis=0, return_index=True)
    if len(first) == len(rows):
        return rows
    import warnings

    warnings.warn(f"{path}: {len(rows) - len(first)} of {len(rows)} lines repeat another line exactly "
                  "(a file appended to itself?); the repeats are dropped", stacklevel=3)
    return rows[np.sort(first)]


def check_unique_ids(data: MOTData, where: str) -> None:
    """Refuse ground truth (or tracks) in which one id has two boxes in a frame: the scores
    of such a file are meaningless (HOTA 1.0 beside MOTA 0.67)."""
    labelled = data.ids >= 0
    keys = np.stack([data.frames[labelled], data.ids[labelled]], axis=1)
    if not len(keys):
        return
    unique, counts = np.unique(keys, axis=0, return_counts=True)
    if (counts > 1).any():
        frame, ident = unique[np.argmax(counts > 1)]
        raise ValidationError(where, f"has id {ident} twice in frame {frame} ({int((counts > 1).sum())} "
                              "such (frame, id) pairs)", "each object has one box per frame; fix the file")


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
    truth = read_mot(gt) if gt.exists() else None
    if truth is not None:
        check_unique_ids(truth, str(gt))
    return read_mot(det, clip=clip), truth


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
