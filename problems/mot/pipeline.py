"""Detections in, tracks and metrics out: what ``qvision track`` runs."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qvision.errors import ValidationError
from qvision.files import check_output_folder, staged_folder

from .baseline import hungarian_tracker
from .crossings import repair_crossings
from .defaults import DETECTIONS
from .duplicates import drop_shadow_tracks, trim_shadow_ends
from .features import SimilarityModel, default_model
from .filling import fill_gaps
from .hops import split_identity_hops
from .linking import link_tracks
from .motchallenge import (
    MOTData,
    noisy_detections,
    read_mot,
    sample_sequence,
    strip_ids,
    write_mot,
)
from .motion import (
    auto_horizon,
    auto_motion_weight,
    blend_motion,
    motion_tracker,
    track_velocities,
)
from .nmp import NMPSimilarity, default_nmp
from .options import TRACKING
from .reconnect import DECIDED_GAP, reconnect_fragments
from .smoothing import smooth_tracks
from .takeovers import return_taken_continuations
from .tracking import track
from .windows import WindowRecord

_DEFAULT = TRACKING.defaults()

__all__ = ["TrackOutput", "track_detections", "write_sample", "similarity_model", "default_similarity"]



BASELINES = {"motion": motion_tracker, "hungarian": hungarian_tracker}
SHIPPED_MODELS = {"logistic": default_model, "nmp": default_nmp}


def default_similarity() -> str:
    """``"nmp"``: the better model on the development matrix (:mod:`.conditions`); it
    scores in numpy, so torch (an optional extra) is only needed to train one."""
    return "nmp"


def similarity_name(model) -> str:
    """What a run reports as its similarity: a shipped name or the model file."""
    if isinstance(model, (SimilarityModel, NMPSimilarity)):
        return type(model).__name__
    return default_similarity() if model is None else str(model)


def similarity_model(model: "SimilarityModel | NMPSimilarity | str | Path | None" = None):
    """A similarity model: given, shipped by name (``"logistic"``, ``"nmp"``; default
    :func:`default_similarity`), or loaded from a file (``.npz`` or ``.pt``: NMP, else logistic JSON)."""
    if isinstance(model, (SimilarityModel, NMPSimilarity)):
        return model
    model = default_similarity() if model is None else model
    if str(model) in SHIPPED_MODELS:
        return SHIPPED_MODELS[str(model)]()
    if not Path(model).exists():
        raise ValidationError("model", f"{str(model)!r} does not exist as a file, nor is it a "
                              f"shipped model ({', '.join(SHIPPED_MODELS)})",
                              "give one of those names or the path of a model file")
    if Path(model).suffix in (".npz", ".pt"):
        return NMPSimilarity.load(model)
    return SimilarityModel.load(model)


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


def track_detections(detections: MOTData, *, solver: str = _DEFAULT["solver"],
                     window: int = _DEFAULT["window"], max_gap: int = _DEFAULT["max_gap"],
                     tracks: int | None = _DEFAULT["tracks"], beta: float = _DEFAULT["beta"],
                     model: SimilarityModel | NMPSimilarity | str | Path | None = _DEFAULT["model"],
                     baseline: str | None = _DEFAULT["baseline"], max_age: int = _DEFAULT["max_age"],
                     min_score: float = _DEFAULT["min_score"],
                     motion_weight: float | str | None = _DEFAULT["motion_weight"], warm_start: bool = _DEFAULT["warm_start"],
                     split: bool = _DEFAULT["split"], components: bool = _DEFAULT["components"],
                     max_part: int | float = _DEFAULT["max_part"], encoding: str = _DEFAULT["encoding"],
                     link: bool = _DEFAULT["link"], reconnect: bool = _DEFAULT["reconnect"],
                     horizon: int | str = _DEFAULT["horizon"], drop_duplicates: bool = _DEFAULT["drop_duplicates"],
                     crossings: bool = _DEFAULT["crossings"], takeovers: bool = _DEFAULT["takeovers"],
                     hops: bool = _DEFAULT["hops"],
                     fill: bool = _DEFAULT["fill"], smooth: int = _DEFAULT["smooth"],
                     workers: int | None = _DEFAULT["workers"], scheduler: str | None = _DEFAULT["scheduler"],
                     progress: bool = _DEFAULT["progress"], **solver_params) -> TrackOutput:
    """Track detections with the QUBO tracker (or a baseline) and return MOT rows.

    The motion tracker (:func:`~.motion.motion_tracker`, Kalman-predicted IoU) runs first:
    its tracks give every detection a velocity for the similarity's predicted-IoU feature,
    are the warm start of every window (``warm_start``: MIQP solvers take it as a MIP
    start, annealers start their reads there, and a window that ends without a proven
    optimum keeps the better of its answer and the start, see :func:`~.tracking.track`),
    move every pair score towards their answer by ``motion_weight``, each pair as far as
    the tracker matched both boxes clearly (:func:`~.motion.blend_motion`; ``None`` or
    ``"auto"``, the default: by :func:`~.motion.auto_motion_weight`, 0.3 in full where the detector misses
    so often that the motion tracks lack more than 28 % of their frames, else 0),
    and join tracks across gaps longer than ``max_gap`` (``link``,
    :func:`~.linking.link_tracks`); ``hops`` cuts tracks where their velocity jumps (one
    track running on from one person to another, :func:`~.hops.split_identity_hops`);
    ``reconnect`` then joins fragments of one person across
    gaps of more than :data:`~.reconnect.DECIDED_GAP` and up to ``horizon`` frames by their motion (:func:`~.reconnect.reconnect_fragments`;
    ``"auto"``, the default: by :func:`~.motion.auto_horizon`, 30 frames where the motion tracks miss as above, else 40),
    ``crossings`` gives two tracks that cross back the continuations their motion either
    side leads to (:func:`~.crossings.repair_crossings`), ``takeovers`` gives the boxes after a
    gap in a track back to a track that ended just before it where that track's motion leads
    to them (:func:`~.takeovers.return_taken_continuations`; re-identification then runs
    again for the tracks it cut), and ``drop_duplicates`` removes
    tracks that sit on another track's boxes most of their life (a detector firing twice on one person, :func:`~.duplicates.drop_shadow_tracks`)
    and, before re-identification, the few first or last boxes of a track that sit on a
    longer one (:func:`~.duplicates.trim_shadow_ends`); re-identification may join across
    the gaps those cuts open, however short.
    ``max_age`` is the classical trackers': frames a track
    may go unseen. Pairs scored below ``min_score`` get no coupling. ``split``: a window
    that stops at its time limit is solved again in halves, and ``components`` solves each
    window as its independent parts, halving windows with a part over ``max_part``
    detections; ``encoding`` picks the parts' binary programs (see :func:`~.tracking.track`). ``fill`` adds
    interpolated boxes for the frames missed inside each track
    (:func:`~.filling.fill_gaps`, confidence −2); before that, ``smooth`` replaces each
    box by the constant-velocity line through its track's boxes within that many frames
    of it (:func:`~.smoothing.smooth_tracks`; 0 keeps the detector's boxes).
    """
    # Every option checked by its one declaration (options.py) before any work; locals()
    # holds only the arguments here.
    TRACKING.check({name: value for name, value in locals().items() if name in TRACKING.options})
    start = time.perf_counter()
    windows: list[WindowRecord] = []
    name = None
    if baseline is not None:
        labels = BASELINES[baseline](detections, max_age=max_age)
    else:
        name = similarity_name(model)
        model = similarity_model(model)
        margins = None
        if motion_weight in (None, "auto"):  # the default follows the miss rate, unscaled by margins
            motion = motion_tracker(detections, max_age=max_age)
            motion_weight = auto_motion_weight(motion, detections.frames)
        elif motion_weight:  # the match margins only where the blend reads them
            motion, margins = motion_tracker(detections, max_age=max_age, margins=True)
        else:
            motion = motion_tracker(detections, max_age=max_age)
        if horizon == "auto":  # so does the re-identification horizon
            horizon = auto_horizon(motion, detections.frames)
        similarity = model.similarity(detections, max_gap, track_velocities(detections, motion))
        if motion_weight:
            similarity = blend_motion(similarity, motion, motion_weight, detections.frames, margins)
        similarity = similarity[similarity[:, 2] >= min_score]
        outcome = track(detections.frames, similarity, solver=solver, window=window,
                        max_gap=max_gap,
                        tracks=tracks, beta=beta, workers=workers, scheduler=scheduler,
                        progress=progress, warm_start=motion if warm_start else None, split=split,
                        components=components, max_part=max_part, encoding=encoding,
                        **solver_params)
        labels, windows = outcome.labels, outcome.windows
        if link:
            labels = link_tracks(labels, detections.frames, motion, max_age, min_gap=max_gap)
        if hops:
            labels = split_identity_hops(labels, detections.frames, detections.boxes)
        untrimmed = labels
        if drop_duplicates:  # a piece cut off its double boxes can then be re-identified
            labels = trim_shadow_ends(labels, detections.frames, detections.boxes)
        def reidentify(labels, untrimmed=None):
            return reconnect_fragments(labels, detections.frames, detections.boxes,
                                       min_gap=min(max_gap, DECIDED_GAP), horizon=int(horizon),
                                       untrimmed=untrimmed)
        if reconnect:
            labels = reidentify(labels, untrimmed)
        if takeovers:
            taken = return_taken_continuations(labels, detections.frames, detections.boxes)
            if reconnect and (taken != labels).any():  # a track cut free may join a later fragment
                taken = reidentify(taken)
            labels = taken
        if crossings:
            labels = repair_crossings(labels, detections.frames, detections.boxes)
        if drop_duplicates:
            labels = drop_shadow_tracks(labels, detections.frames, detections.boxes)
    seconds = time.perf_counter() - start
    kept = labels >= 0
    result = MOTData(detections.frames[kept], labels[kept] + 1, detections.boxes[kept],
                     detections.conf[kept])
    if smooth:
        result = smooth_tracks(result, smooth)
    if fill:
        result = fill_gaps(result)
    lo, hi = detections.frame_range
    return TrackOutput(result, seconds, hi - lo + 1, windows, name, labels,
                       float(motion_weight or 0.0) if baseline is None else 0.0)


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
