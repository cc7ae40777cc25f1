"""Detections in, tracks and metrics out: what ``qvision track`` runs."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from qvision.errors import ValidationError
from qvision.files import check_output_folder
from qvision.params import Choice

from .baseline import hungarian_tracker
from .features import SimilarityModel, default_model
from .filling import fill_gaps
from .model import DEFAULT_MAX_GAP
from .motchallenge import MOTData, noisy_detections, read_mot, sample_sequence, strip_ids, write_mot
from .tracking import track

__all__ = ["TrackOutput", "track_detections", "write_sample"]

BASELINE = Choice(None, ("hungarian",), doc="a classical tracker instead of the QUBO one")
DETECTIONS = Choice("test", ("test", "gt-noise"), doc="where the sample's detections come from")
DEFAULT_MAX_AGE = 10  # the Hungarian tracker's own default, independent of --max-gap


@dataclass
class TrackOutput:
    """Tracks as MOTChallenge rows (false positives removed) and how they were made."""

    result: MOTData
    seconds: float
    num_frames: int
    windows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def seconds_per_frame(self) -> float:
        return self.seconds / max(self.num_frames, 1)


def track_detections(detections: MOTData, *, solver: str = "scip", window: int = 20,
                     max_gap: int = DEFAULT_MAX_GAP, tracks: int | None = None, beta: float = -0.1,
                     model: SimilarityModel | str | Path | None = None,
                     baseline: str | None = None, max_age: int = DEFAULT_MAX_AGE,
                     warm_start: bool = True, fill: bool = True, workers: int | None = None,
                     scheduler: str | None = None, progress: bool = True,
                     **solver_params) -> TrackOutput:
    """Track detections with the QUBO tracker (or a baseline) and return MOT rows.

    ``max_age`` is the Hungarian tracker's: frames a track may go unseen, whether it runs
    as the baseline or as the warm start of every window (``warm_start``, on by default: a
    window that ends without a proven optimum keeps the better of its incumbent and the
    Hungarian tracks, see :func:`~.tracking.track`). ``fill`` adds interpolated boxes for
    the frames missed inside each track (:func:`~.filling.fill_gaps`, confidence −2).
    """
    BASELINE.ensure(baseline, "track_detections", "baseline")
    if not float(max_age).is_integer() or max_age < 1:
        raise ValidationError("max_age", f"is {max_age!r}", "use at least 1 frame")
    start = time.perf_counter()
    windows: list[dict[str, Any]] = []
    if baseline is not None:
        labels = hungarian_tracker(detections, max_age=int(max_age))
    else:
        if not isinstance(model, SimilarityModel):
            model = default_model() if model is None else SimilarityModel.load(model)
        similarity = model.similarity(detections, max_gap)
        outcome = track(detections.frames, similarity, solver=solver, window=window,
                        max_gap=max_gap,
                        tracks=tracks, beta=beta, workers=workers, scheduler=scheduler,
                        progress=progress,
                        warm_start=hungarian_tracker(detections, max_age=int(max_age)) if warm_start else None,
                        **solver_params)
        labels, windows = outcome.labels, outcome.windows
    seconds = time.perf_counter() - start
    kept = labels >= 0
    result = MOTData(detections.frames[kept], labels[kept] + 1, detections.boxes[kept],
                     detections.conf[kept])
    if fill:
        result = fill_gaps(result)
    lo, hi = detections.frame_range
    return TrackOutput(result, seconds, hi - lo + 1, windows)


def write_sample(name: str, out: str | Path, *, detections: str = "test", seed: int = 0,
                 drop_rate: float = 0.1, jitter: float = 0.05,
                 false_positives: float = 0.05, force: bool = False) -> Path:
    """Lay out a motmetrics sample as a MOTChallenge folder (``det/det.txt``, ``gt/gt.txt``).

    ``detections="test"`` takes the shipped tracker output with its ids removed;
    ``"gt-noise"`` makes detections from the ground truth with seeded noise. A folder that
    exists and is not empty is refused unless ``force``.
    """
    DETECTIONS.ensure(detections, "write_sample", "detections")
    check_output_folder(Path(out), force=force)
    files = sample_sequence(name)
    gt = read_mot(files["gt"])
    if detections == "test":
        if "test" not in files:
            raise ValidationError("detections", f"{name} ships no test.txt", "use gt-noise")
        dets = strip_ids(read_mot(files["test"]))
    else:
        dets = noisy_detections(gt, drop_rate=drop_rate, jitter=jitter,
                                false_positives=false_positives, seed=seed)
    out = Path(out)
    write_mot(out / "det" / "det.txt", dets, force=force)
    write_mot(out / "gt" / "gt.txt", gt, force=force)
    return out
