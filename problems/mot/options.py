"""The tracking options, declared once: :func:`~.pipeline.track_detections` and
:func:`~.tracking.track` read their defaults here and check their values here, and
``qvision track`` builds its flags from here (a light module: ``--help`` loads no solver).

>>> TRACKING.defaults()["max_gap"] == DEFAULT_MAX_GAP
True
>>> TRACKING.check({"window": 1})
Traceback (most recent call last):
...
qvision.errors.ParameterError: function 'track_detections' parameter window: is 1; use an integer >= 2
"""

from __future__ import annotations

import os
from typing import Any

from qvision.options import Option, Options
from qvision.params import Bool, Choice, Float, Int, OneOf, Param, Text, _Reject

from .defaults import (
    BASELINE,
    DEFAULT_BETA,
    DEFAULT_HORIZON,
    DEFAULT_HORIZON_CHOICE,
    DEFAULT_MAX_AGE,
    DEFAULT_MAX_GAP,
    DEFAULT_MAX_PART,
    DEFAULT_MIN_SCORE,
    DEFAULT_MOTION_WEIGHT,
    DEFAULT_SMOOTH,
    DEFAULT_SOLVER,
    DEFAULT_WINDOW,
    HIGH_MISS_HORIZON,
    MAX_GAP,
    MAX_HORIZON,
    MAX_SMOOTH,
    MAX_TRACKS,
)

__all__ = ["TRACKING", "SimilarityParam", "ENCODING"]


class SimilarityParam(Param):
    """The similarity of a tracker: a name (``nmp``, ``logistic``), a model file, or a
    model object (anything with a ``similarity`` method); ``None`` for the default."""

    def _check(self, value: Any) -> Any:
        if isinstance(value, os.PathLike) or hasattr(value, "similarity"):
            return value
        if not isinstance(value, str) or not value.strip():
            raise _Reject
        return value

    def _rule(self) -> str:
        return "'nmp', 'logistic', a model file or a similarity model"

    def _bad_examples(self) -> list[Any]:
        return ["", 3]


ENCODING = Choice("auto", ("auto", "thesis", "exclusion"),
                  doc="binary program of a window part: the thesis' one-hot rows with dummy variables, "
                  "or one variable per detection and track with pairwise exclusions; auto: exclusions "
                  "for samplers, the thesis' for the rest")

TRACKING = Options("track_detections", {
    "solver": Option(Text(DEFAULT_SOLVER, doc="solver of every window"), "--solver"),
    "baseline": Option(BASELINE, "--baseline"),
    "window": Option(Int(DEFAULT_WINDOW, low=2, doc="frames per window"), "--window"),
    "max_gap": Option(Int(DEFAULT_MAX_GAP, low=1, high=MAX_GAP,
                          doc="maximum frame gap Δf_max (capped: every pair of detections that far "
                          "apart is a coupling)"), "--max-gap", aliases=("--gap",)),
    "tracks": Option(Int(None, low=1, high=MAX_TRACKS,
                         doc="real tracks per window (default: densest frame + 1; capped: variables "
                         "grow with tracks x detections)"), "--tracks"),
    "max_age": Option(Int(DEFAULT_MAX_AGE, low=1,
                          doc="frames the motion and Hungarian trackers (baselines, warm start, "
                          "linking) keep an unseen track"), "--max-age"),
    "min_score": Option(Float(DEFAULT_MIN_SCORE, low=-1.0, high=1.0,
                              doc="leave pairs scored below this out of the problem (fewer couplings)"),
                        "--min-score"),
    "motion_weight": Option(OneOf(DEFAULT_MOTION_WEIGHT, Float(low=0.0, high=1.0), Choice("auto", ("auto",)),
                                  optional=True, doc="weight of the motion tracker's tracks in every pair score, "
                                  "scaled by how clearly it matched each box (0: the similarity "
                                  "alone, 1: the motion tracker's answer; auto, the default: 0.3 "
                                  "unscaled where its tracks miss over 0.28 of their frames, else 0)"),
                            "--motion-weight"),
    "link": Option(Bool(True, doc="join tracks across gaps longer than max_gap by the motion tracker"),
                   "--no-link"),
    "reconnect": Option(Bool(True, doc="re-identify fragments of one person across long gaps by "
                             "their motion"), "--no-reconnect"),
    "horizon": Option(OneOf(DEFAULT_HORIZON_CHOICE, Int(low=1, high=MAX_HORIZON), Choice("auto", ("auto",)),
                            doc="longest gap (frames) a fragment is re-identified across (auto, the default: "
                            f"{HIGH_MISS_HORIZON} where the motion tracks miss over 0.28 of their frames, else "
                            f"{DEFAULT_HORIZON})"), "--horizon"),
    "hops": Option(Bool(True, doc="cut tracks where their velocity jumps (a track running on from "
                        "one person to another)"), "--no-hops"),
    "crossings": Option(Bool(True, doc="let the motion either side of a crossing decide the ids of "
                             "two tracks that cross (off: as the problem gave them)"), "--no-crossings"),
    "takeovers": Option(Bool(True, doc="give the boxes after a gap in a track back to a track that ended "
                             "just before, where that track's motion leads to them (one friend's track "
                             "running on along the other while both are missed)"), "--no-takeovers"),
    "drop_duplicates": Option(Bool(True, doc="drop tracks that sit on another track's boxes most of "
                                   "their life, as a detector's double boxes"), "--keep-duplicates"),
    "fill": Option(Bool(True, doc="add interpolated boxes (confidence -2) in a track's gaps"),
                   "--no-fill"),
    "smooth": Option(Int(DEFAULT_SMOOTH, low=0, high=MAX_SMOOTH,
                         doc="replace each box by the constant-velocity line through its track's "
                         "boxes within FRAMES frames of it (detector box noise averaged out; 0: the "
                         "given boxes)"), "--smooth", metavar="FRAMES"),
    "split": Option(Bool(True, doc="solve a window that stops at its time limit again in halves "
                         "(off: keep it as it is)"), "--no-split"),
    "components": Option(Bool(True, doc="solve each window as its independent parts (off: as one "
                              "problem, as the thesis does; slower, the same optimum where tracks "
                              "suffice)"), "--whole-windows"),
    "max_part": Option(Float(DEFAULT_MAX_PART, low=1, infinite=True,
                             doc="detections of a window's largest part above which the window is "
                             "halved (inf: never)")),
    "encoding": Option(ENCODING, "--encoding"),
    "warm_start": Option(Bool(True, doc="start windows from the motion tracker's tracks (and fall "
                              "back to them)"), "--no-warm-start"),
    "beta": Option(Float(DEFAULT_BETA, doc="objective per false positive (negative: a small reward, "
                         "as in the thesis)"), "--beta"),
    "model": Option(SimilarityParam(None, doc="similarity: 'nmp' (message passing), 'logistic' or a "
                                    "model file (.json logistic, .npz or .pt NMP)"), "--model"),
    "workers": Option(Int(None, low=0, doc="worker processes (default: all cores; 0 runs in-process)"),
                      "--workers"),
    "scheduler": Option(Text(None, doc="Dask scheduler address or 'local'"), "--scheduler"),
    "progress": Option(Bool(True, doc="show a progress bar")),
})
