"""Detections in, tracks and metrics out: what ``qvision track`` runs."""

from __future__ import annotations

import inspect
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qvision.errors import ValidationError
from qvision.files import check_output_folder, staged_folder

from .config import DETECTIONS, TRACKING, TrackingConfig, tracking_options
from .motchallenge import MOTData, noisy_detections, read_mot, sample_sequence, strip_ids, write_mot
from .similarity_models import default_similarity, similarity_model, similarity_name
from .stages import Tracks, run_stages
from .window_jobs import WindowRecord

__all__ = ["TrackOutput", "track_detections", "write_sample", "similarity_model", "default_similarity"]


@dataclass
class TrackOutput:
    """Tracks as MOTChallenge rows (false positives removed) and how they were made."""

    result: MOTData
    seconds: float
    num_frames: int
    windows: list[WindowRecord] = field(default_factory=list)
    similarity: str | None = None  # the similarity model used (None for a baseline)
    labels: np.ndarray | None = None  # track of every input detection (0..), -1: false positive
    motion_weight: float = 0.0  # the motion tracker's weight in the pair scores, as used

    @property
    def seconds_per_frame(self) -> float:
        return self.seconds / max(self.num_frames, 1)


def track_detections(detections: MOTData, config: TrackingConfig | None = None, **options) -> TrackOutput:
    """Track detections with the QUBO tracker (or a baseline) and return MOT rows.

    The run is the :data:`~.stages.STAGES` that the options turn on, in order: the motion
    tracker (:func:`~.motion.motion_tracker`, Kalman-predicted IoU), whose tracks give every
    detection a velocity for the similarity's predicted-IoU feature, are the warm start of
    every window (``warm_start``: MIQP solvers take it as a MIP start, annealers start their
    reads there, and a window that ends without a proven optimum keeps the better of its
    answer and the start) and move every pair score towards their answer by
    ``motion_weight`` (:func:`~.motion.blend_motion`; ``"auto"``: by
    :func:`~.motion.auto_motion_weight`); the similarity's pair scores; the windows' problems,
    solved and stitched (:func:`~.window_solve.track`); then the repairs: ``link`` joins
    tracks across gaps longer than ``max_gap`` by the motion tracker
    (:func:`~.motion_links.link_tracks`), ``hops`` cuts tracks where their velocity jumps
    (:func:`~.velocity_jumps.split_identity_hops`), ``drop_duplicates`` trims the ends of a
    track that sit on a longer one (:func:`~.double_boxes.trim_shadow_ends`), ``reconnect``
    joins fragments of one person across gaps of up to ``horizon`` frames by their motion
    (:func:`~.reidentify.reconnect_fragments`), ``takeovers`` gives the boxes after a gap
    back to a track that ended just before it where its motion leads to them
    (:func:`~.hand_backs.return_taken_continuations`), ``crossings`` gives two crossing
    tracks the continuations their motion leads to (:func:`~.crossings.repair_crossings`),
    and ``drop_duplicates`` removes tracks that sit on another's boxes most of their life
    (:func:`~.double_boxes.drop_shadow_tracks`); finally ``smooth`` fits each box to its
    track's constant-velocity line (:func:`~.smoothing.smooth_tracks`) and ``fill`` adds
    interpolated boxes in a track's gaps (:func:`~.filling.fill_gaps`, confidence −2).

    Parameters
    ----------
    detections : MOTData
        Detections sorted by frame (their ids are ignored).
    config : TrackingConfig, optional
        Every option at once; ``**options`` change some of them (each checked by its
        declaration, :data:`~.config.TRACKING`; the manual lists them all).
    **options
        Options by name (``window=20``, ``solver="neal"``); any other name is a parameter of
        the windows' solver (``num_reads=200``).

    Returns
    -------
    TrackOutput
    """
    config, solver_params = tracking_options(options, config)
    start = time.perf_counter()
    tracking = run_stages(Tracks(detections, solver_params=solver_params), config, until="double boxes")
    seconds = time.perf_counter() - start
    tracking = run_stages(tracking, config, after="double boxes")
    lo, hi = detections.frame_range
    return TrackOutput(tracking.result, seconds, hi - lo + 1, list(tracking.windows),
                       None if config.baseline is not None else similarity_name(config.model),
                       tracking.labels, float(tracking.motion_weight or 0.0))


track_detections.__signature__ = TRACKING.signature(
    [inspect.Parameter("detections", inspect.Parameter.POSITIONAL_OR_KEYWORD),
     inspect.Parameter("config", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None)],
    [inspect.Parameter("solver_params", inspect.Parameter.VAR_KEYWORD)])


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
    with staged_folder(out, force=force) as stage:  # a failure halfway leaves no half-written sequence
        write_mot(stage / "det" / "det.txt", dets)
        write_mot(stage / "gt" / "gt.txt", gt)
    return out
