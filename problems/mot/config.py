"""The tracking family's options and defaults, declared once.

:data:`TRACKING` declares every option of ``qvision track`` (its default, rule and doc);
:class:`TrackingConfig`, the value a tracking run carries, is made from it, and so are the
command's flags, :func:`~.tracker.track_detections`' signature, its checks and the manual's
option table (:func:`option_table`). How each default was chosen, on which development
data, is in the manual (``docs/guide/defaults.md``). A light module: the CLI's
``--help`` reads it without loading the solvers, the similarity models or scipy.

>>> TrackingConfig().max_gap == DEFAULT_MAX_GAP
True
>>> TrackingConfig(window=1)
Traceback (most recent call last):
...
qvision.errors.ParameterError: function 'track_detections' parameter window: is 1; use an integer >= 2
"""

from __future__ import annotations

import os
from typing import Any

from qvision.errors import ValidationError
from qvision.options import Option, Options
from qvision.params import Bool, Choice, Float, Int, OneOf, Param, Text, _Reject

__all__ = ["TRACKING", "TrackingConfig", "tracking_options", "option_table", "SimilarityParam", "ENCODING",
           "DEFAULT_MAX_GAP", "DEFAULT_WINDOW", "DEFAULT_MAX_PART", "DEFAULT_MAX_AGE",
           "DEFAULT_MIN_SCORE", "FILLED_CONF", "BASELINE", "DETECTIONS", "MAX_GAP", "MAX_TRACKS",
           "MAX_GENERATED_FRAMES", "MAX_GENERATED_DETECTIONS", "DEFAULT_HORIZON", "HIGH_MISS_HORIZON",
           "DEFAULT_HORIZON_CHOICE", "MAX_HORIZON", "DEFAULT_SMOOTH", "MAX_SMOOTH", "DEFAULT_BETA",
           "DEFAULT_SOLVER", "DEFAULT_MOTION_WEIGHT", "AUTO_MOTION_MISSED", "AUTO_MOTION_WEIGHT"]

# Chosen on the development matrix and crowds (benchmarks/robustness.py, crowds.py); what
# was measured for each: docs/guide/defaults.md.
DEFAULT_MAX_GAP = 3             # Δf_max: as good as 5 in 1/3.7 of the time; longer gaps re-identify
DEFAULT_BETA = -0.1             # the thesis' objective per false positive (a small reward)
DEFAULT_SOLVER = "scip"
DEFAULT_WINDOW = 30             # frames: better than 10, 20 or the whole sequence on development sets
DEFAULT_MAX_PART = 20           # detections: SCIP's time grows steeply above it, accuracy does not
DEFAULT_MAX_AGE = 10            # the classical trackers' own default, independent of --max-gap
DEFAULT_MIN_SCORE = -0.9        # pairs below it (p < 0.05) get no coupling: SCIP 2-3x faster
DEFAULT_HORIZON = 40            # frames a person may go unseen and be re-identified by motion
HIGH_MISS_HORIZON = 30          # ... where the detector misses so often a longer gap is someone else
DEFAULT_HORIZON_CHOICE = "auto"
DEFAULT_SMOOTH = 4              # frames either side a box's line is fitted on (jitter averaged out)
DEFAULT_MOTION_WEIGHT = "auto"  # the weight follows the detector's miss rate (None means the same)
AUTO_MOTION_MISSED = 0.28       # the missed share between the two groups development inputs fall in
AUTO_MOTION_WEIGHT = 0.3        # the motion tracker's weight above it, unscaled by match margins
# Confidence written on a filled box: -1 is MOTChallenge's "no score", seen on real detections.
FILLED_CONF = -2.0

# Budgets on the size knobs (the CLI's and the generator's): beyond them a window is
# millions of couplings, not a tracking problem.
MAX_GAP = 1000
MAX_TRACKS = 1000
MAX_HORIZON = 100_000
MAX_SMOOTH = 10_000
MAX_GENERATED_FRAMES = 10_000
MAX_GENERATED_DETECTIONS = 1000

BASELINE = Choice(None, ("motion", "hungarian"), doc="a classical tracker instead of the QUBO one")
DETECTIONS = Choice("test", ("test", "gt-noise"), doc="where the sample's detections come from")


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
                                  "alone, 1: the motion tracker's answer; auto, the default: "
                                  f"{AUTO_MOTION_WEIGHT} unscaled where its tracks miss over "
                                  f"{AUTO_MOTION_MISSED} of their frames, else 0)"),
                            "--motion-weight"),
    "link": Option(Bool(True, doc="join tracks across gaps longer than max_gap by the motion tracker"),
                   "--no-link"),
    "reconnect": Option(Bool(True, doc="re-identify fragments of one person across long gaps by "
                             "their motion"), "--no-reconnect"),
    "horizon": Option(OneOf(DEFAULT_HORIZON_CHOICE, Int(low=1, high=MAX_HORIZON), Choice("auto", ("auto",)),
                            doc="longest gap (frames) a fragment is re-identified across (auto, the default: "
                            f"{HIGH_MISS_HORIZON} where the motion tracks miss over {AUTO_MOTION_MISSED} of "
                            f"their frames, else {DEFAULT_HORIZON})"), "--horizon"),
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

TrackingConfig = TRACKING.config_class("TrackingConfig", doc="""Every option of a tracking run,
checked: one field per option of :data:`TRACKING`, with its declared default.

``TrackingConfig(window=20)`` checks every field (a :class:`~qvision.ParameterError` naming
the option and its rule); ``config.replace(fill=False)`` is a checked copy. The manual's
option table lists the fields (:func:`option_table`).
""")
TrackingConfig.__module__ = __name__


def tracking_options(options: dict[str, Any], config: TrackingConfig | None = None,
                     function: str | None = None) -> tuple[TrackingConfig, dict[str, Any]]:
    """``(config, solver parameters)`` from keyword arguments: the names :data:`TRACKING`
    declares change ``config`` (default :class:`TrackingConfig`), checked, refusals naming
    ``function``; every other name is a parameter of the windows' solver.

    >>> config, solver_params = tracking_options({"window": 12, "num_reads": 50})
    >>> config.window, solver_params
    (12, {'num_reads': 50})
    """
    if config is not None and not isinstance(config, TrackingConfig):
        raise ValidationError("config", f"is {type(config).__name__}", "give a TrackingConfig, or options by name")
    given = {name: value for name, value in options.items() if name in TRACKING.options}
    solver_params = {name: value for name, value in options.items() if name not in given}
    base = TrackingConfig() if config is None else config
    return (TRACKING.changed(base, given, function) if given else base), solver_params


def option_table() -> str:
    """The options as a Markdown table (option, flag, default, what it does), for the manual.

    >>> option_table().splitlines()[2].startswith("| `solver` | `--solver` | `scip` |")
    True
    """
    rows = ["| option | flag | default | what it does |", "|---|---|---|---|"]
    for name, option in TRACKING.options.items():
        param = option.param
        flag = f"`{option.flag}`" if option.flag else "(Python only)"
        rows.append(f"| `{name}` | {flag} | `{param.default}` | {param.doc}; {param.rule()} |")
    return "\n".join(rows)
