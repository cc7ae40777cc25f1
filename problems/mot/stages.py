"""The tracker as an ordered list of named stages.

A :class:`Tracks` is a tracking in progress: the detections, the labels so far and what
earlier stages found (the motion tracker's tracks, the pair scores, the windows' records).
A stage is ``stage(tracks, config) -> tracks`` (a :class:`Stage`: a name, that function
and the option that turns it on); :data:`STAGES` lists them in the order
:func:`~.tracker.track_detections` runs them, and :func:`run_stages` runs the ones a
:class:`~.config.TrackingConfig` turns on. Each repair is a function of the labels, frames
and boxes in its own module; the stages here only hand it what it reads.

>>> [stage.name for stage in STAGES][:4]
['baseline', 'motion', 'similarity', 'windows']
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .baseline import hungarian_tracker
from .config import TrackingConfig
from .crossings import repair_crossings
from .double_boxes import drop_shadow_tracks, trim_shadow_ends
from .filling import fill_gaps
from .hand_backs import return_taken_continuations
from .motchallenge import MOTData
from .motion import auto_horizon, auto_motion_weight, blend_motion, motion_tracker, track_velocities
from .motion_links import link_tracks
from .reidentify import DECIDED_GAP, reconnect_fragments
from .similarity_models import similarity_model
from .smoothing import smooth_tracks
from .velocity_jumps import split_identity_hops
from .window_jobs import WindowRecord
from .window_solve import track

__all__ = ["Tracks", "Stage", "STAGES", "run_stages", "BASELINES"]

BASELINES = {"motion": motion_tracker, "hungarian": hungarian_tracker}


@dataclass(frozen=True)
class Tracks:
    """A tracking in progress: the detections and what the stages so far made of them.

    Attributes
    ----------
    detections : MOTData
        The input, sorted by frame.
    labels : (N,) int array or None
        Track of every detection so far (``-1``: a false positive); ``None`` before a solve.
    motion : (N,) int array or None
        The motion tracker's labels (warm start, linking, the motion weight).
    margins : (N,) array or None
        How clearly the motion tracker matched each detection (where the blend reads them).
    similarity : (m, 3) array or None
        Pair scores ``(a, b, score)`` over detection indices.
    windows : tuple of WindowRecord
        What each window's solve did.
    untrimmed : (N,) int array or None
        The labels before the double-box ends were trimmed (re-identification reads them).
    motion_weight, horizon
        The motion weight and re-identification horizon the run uses (``"auto"`` resolved).
    result : MOTData or None
        The output rows, once the labels are final (then smoothed and filled).
    solver_params : dict
        Parameters of the windows' solver beyond the config (``num_reads=...``).
    """

    detections: MOTData
    labels: np.ndarray | None = None
    motion: np.ndarray | None = None
    margins: np.ndarray | None = None
    similarity: np.ndarray | None = None
    windows: tuple[WindowRecord, ...] = ()
    untrimmed: np.ndarray | None = None
    motion_weight: float = 0.0
    horizon: int | None = None
    result: MOTData | None = None
    solver_params: dict = dataclasses.field(default_factory=dict)

    def with_labels(self, labels: np.ndarray) -> "Tracks":
        return dataclasses.replace(self, labels=labels)

    def repaired(self, repair: Callable[..., np.ndarray]) -> "Tracks":
        """The labels after ``repair(labels, frames, boxes)``."""
        return self.with_labels(repair(self.labels, self.detections.frames, self.detections.boxes))


@dataclass(frozen=True)
class Stage:
    """A named step of the tracker, run where ``runs(config)`` says so."""

    name: str
    apply: Callable[[Tracks, TrackingConfig], Tracks]
    runs: Callable[[TrackingConfig], bool]


def _baseline(tracks: Tracks, config: TrackingConfig) -> Tracks:
    return tracks.with_labels(BASELINES[config.baseline](tracks.detections, max_age=config.max_age))


def _motion(tracks: Tracks, config: TrackingConfig) -> Tracks:
    """The motion tracker's tracks, and the motion weight and horizon they imply."""
    detections, weight, margins = tracks.detections, config.motion_weight, None
    if weight in (None, "auto"):  # the default follows the miss rate, unscaled by margins
        motion = motion_tracker(detections, max_age=config.max_age)
        weight = auto_motion_weight(motion, detections.frames)
    elif weight:  # the match margins only where the blend reads them
        motion, margins = motion_tracker(detections, max_age=config.max_age, margins=True)
    else:
        motion = motion_tracker(detections, max_age=config.max_age)
    horizon = auto_horizon(motion, detections.frames) if config.horizon == "auto" else config.horizon
    return dataclasses.replace(tracks, motion=motion, margins=margins, motion_weight=weight,
                               horizon=int(horizon))


def _similarity(tracks: Tracks, config: TrackingConfig) -> Tracks:
    """Pair scores of the model, blended with the motion tracks, weak pairs left out."""
    detections = tracks.detections
    model = similarity_model(config.model)
    similarity = model.similarity(detections, config.max_gap, track_velocities(detections, tracks.motion))
    if tracks.motion_weight:
        similarity = blend_motion(similarity, tracks.motion, tracks.motion_weight, detections.frames,
                                  tracks.margins)
    return dataclasses.replace(tracks, similarity=similarity[similarity[:, 2] >= config.min_score])


def _windows(tracks: Tracks, config: TrackingConfig) -> Tracks:
    """The windows' problems solved and stitched (:func:`~.window_solve.track`)."""
    warm = tracks.motion if config.warm_start else None
    outcome = track(tracks.detections.frames, tracks.similarity, config, warm_start=warm,
                    **tracks.solver_params)
    return dataclasses.replace(tracks, labels=outcome.labels, windows=tuple(outcome.windows))


def _link(tracks: Tracks, config: TrackingConfig) -> Tracks:
    return tracks.with_labels(link_tracks(tracks.labels, tracks.detections.frames, tracks.motion,
                                            config.max_age, min_gap=config.max_gap))


def _trim_double_box_ends(tracks: Tracks, config: TrackingConfig) -> Tracks:
    """A piece cut off its double boxes can then be re-identified (which reads the labels
    before the cut)."""
    trimmed = tracks.repaired(trim_shadow_ends)
    return dataclasses.replace(trimmed, untrimmed=tracks.labels)


def _reidentify(labels, tracks: Tracks, config: TrackingConfig, untrimmed=None) -> np.ndarray:
    detections = tracks.detections
    return reconnect_fragments(labels, detections.frames, detections.boxes,
                               min_gap=min(config.max_gap, DECIDED_GAP), horizon=tracks.horizon,
                               untrimmed=untrimmed)


def _reidentification(tracks: Tracks, config: TrackingConfig) -> Tracks:
    untrimmed = tracks.untrimmed if tracks.untrimmed is not None else tracks.labels
    return tracks.with_labels(_reidentify(tracks.labels, tracks, config, untrimmed))


def _hand_backs(tracks: Tracks, config: TrackingConfig) -> Tracks:
    """Continuations handed back; a track cut free may then join a later fragment."""
    taken = tracks.repaired(return_taken_continuations).labels
    if config.reconnect and (taken != tracks.labels).any():
        taken = _reidentify(taken, tracks, config)
    return tracks.with_labels(taken)


def _rows(tracks: Tracks, config: TrackingConfig) -> Tracks:
    """The final labels as MOTChallenge rows (ids from 1), false positives left out."""
    detections, labels = tracks.detections, tracks.labels
    kept = labels >= 0
    return dataclasses.replace(tracks, result=MOTData(detections.frames[kept], labels[kept] + 1,
                                                        detections.boxes[kept], detections.conf[kept]))


def _qubo(config: TrackingConfig) -> bool:
    return config.baseline is None


STAGES = (
    Stage("baseline", _baseline, lambda c: c.baseline is not None),
    Stage("motion", _motion, _qubo),
    Stage("similarity", _similarity, _qubo),
    Stage("windows", _windows, _qubo),
    Stage("motion links", _link, lambda c: _qubo(c) and c.link),
    Stage("velocity jumps", lambda t, c: t.repaired(split_identity_hops), lambda c: _qubo(c) and c.hops),
    Stage("double-box ends", _trim_double_box_ends, lambda c: _qubo(c) and c.drop_duplicates),
    Stage("re-identification", _reidentification, lambda c: _qubo(c) and c.reconnect),
    Stage("hand-backs", _hand_backs, lambda c: _qubo(c) and c.takeovers),
    Stage("crossings", lambda t, c: t.repaired(repair_crossings), lambda c: _qubo(c) and c.crossings),
    Stage("double boxes", lambda t, c: t.repaired(drop_shadow_tracks), lambda c: _qubo(c) and c.drop_duplicates),
    Stage("rows", _rows, lambda c: True),
    Stage("smoothing", lambda t, c: dataclasses.replace(t, result=smooth_tracks(t.result, c.smooth)),
          lambda c: bool(c.smooth)),
    Stage("filling", lambda t, c: dataclasses.replace(t, result=fill_gaps(t.result)), lambda c: c.fill),
)


def run_stages(tracks: Tracks, config: TrackingConfig, *, until: str | None = None,
               after: str | None = None) -> Tracks:
    """The stages ``config`` turns on, in order: all of them, or those after the stage named
    ``after`` and up to and including the one named ``until``."""
    names = [stage.name for stage in STAGES]
    first = 0 if after is None else names.index(after) + 1
    last = len(STAGES) if until is None else names.index(until) + 1
    for stage in STAGES[first:last]:
        if stage.runs(config):
            tracks = stage.apply(tracks, config)
    return tracks
