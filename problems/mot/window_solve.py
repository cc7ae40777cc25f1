"""Tracking whole sequences: windows solved independently, neighbours stitched (6.3.2)."""

from __future__ import annotations

import dataclasses
import itertools
import time
from contextlib import ExitStack
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from qvision.errors import ValidationError, WindowError

from .components import (
    attraction_components,
    cut_unattracted,
    labelling_objective,
    objective_lower_bound,
)
from .config import DEFAULT_MAX_PART, DEFAULT_WINDOW, TrackingConfig, tracking_options
from .exclusion import ExclusionFrameAssignmentMOT
from .kinematics import track_spans
from .model import FrameAssignmentMOT, split_interrupted
from .window_jobs import PartOutcome, PartSettings, WindowJob, WindowOutcome, WindowRecord
from .window_stitching import stitch

__all__ = ["SequenceTracking", "plan_windows", "split_window", "track", "window_slots",
           "WINDOW_TIME_LIMIT", "WindowError", "DEFAULT_WINDOW", "DEFAULT_MAX_PART",
           "SOLVER_PROFILE", "ENCODINGS", "encoding_for"]

# Seconds per window for solvers that take a time limit, unless the caller gives one. (measured:
# docs/guide/defaults.md)
WINDOW_TIME_LIMIT = 10.0
# Seconds of window solving done in this process before the rest go to a pool (workers=None):
# a pool costs 0.1-0.3 s to start and feed here, more than a 180-frame sequence takes to solve.
SERIAL_SECONDS = 1.0
# Tracks of a part beyond its densest frame's detections: one lets a track end and another
# start within the gap.
SPARE_TRACKS = 1
# The solver profile window parts are solved with, unless the caller gives the parameters:
# many small programs, each warm-started by the motion tracker (see the solver's own
# declaration, e.g. plugins/scip.py).
SOLVER_PROFILE = "warm-started-parts"
# How a window part becomes a binary program. (measured: docs/guide/defaults.md)
ENCODINGS = {"thesis": FrameAssignmentMOT, "exclusion": ExclusionFrameAssignmentMOT}


def encoding_for(solver: str, encoding: str = "auto") -> str:
    """The encoding a window part gets: ``encoding`` itself, or for ``"auto"``
    ``"exclusion"`` where the solver samples a BQM and ``"thesis"`` otherwise."""
    from qvision.plugins_api.registry import get_solver

    if encoding == "auto":
        return "exclusion" if get_solver(solver).consumes == "bqm" else "thesis"
    if not isinstance(encoding, str) or encoding not in ENCODINGS:
        raise ValidationError("encoding", f"is {encoding!r}", f"use one of: auto, {', '.join(ENCODINGS)}")
    return encoding




@dataclass
class SequenceTracking:
    """Global tracks of a sequence.

    Attributes
    ----------
    labels : (N,) int array — global track of every detection, ``-1`` for a false positive.
    windows : list of :class:`~.window_jobs.WindowRecord` — per window its frames, size, solver
        status and time, parts, encoding (:data:`ENCODINGS`) and where it was split from.
    """

    labels: np.ndarray
    windows: list[WindowRecord] = field(default_factory=list)

    @property
    def num_tracks(self) -> int:
        return int(self.labels.max() + 1) if len(self.labels) and self.labels.max() >= 0 else 0


def plan_windows(num_frames: int, window: int, overlap: int) -> list[tuple[int, int]]:
    """``[start, stop)`` frame ranges of ``window`` frames, neighbours sharing ``overlap``."""
    if window <= overlap:
        raise ValidationError("window", f"{window} frames do not exceed the overlap {overlap}",
                              "use a window longer than the frame gap")
    starts = list(range(0, max(num_frames - overlap, 1), window - overlap))
    return [(s, min(s + window, num_frames)) for s in starts]


def split_window(lo: int, hi: int, overlap: int) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Two halves of the frames ``[lo, hi)`` that share ``overlap`` frames, each longer
    than the overlap (so they stitch like planned windows), or ``None`` if too short."""
    middle = (lo + hi - overlap) // 2
    if not lo < middle < hi - overlap:
        return None
    return (lo, middle + overlap), (middle, hi)


def _as_triples(similarity, n: int) -> np.ndarray:
    if sp.issparse(similarity):
        coo = sp.triu(sp.coo_matrix(similarity), 1).tocoo()
        return np.column_stack([coo.row, coo.col, coo.data])
    return np.asarray(similarity, dtype=float).reshape(-1, 3)


def window_slots(labels, frames, num_tracks: int, max_gap: int) -> np.ndarray:
    """Another tracker's labels in one window as the window problem's track slots.

    Tracks are taken by first frame; each gets the slot free longest, provided that slot's
    previous track ended more than ``max_gap`` frames earlier (so the problem does not link
    the two). A track finding no such slot becomes false positives. The result is a valid
    labelling for :meth:`FrameAssignmentMOT.encode` with ``num_tracks`` tracks.
    """
    labels = np.asarray(labels, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    tracked = labels >= 0
    ids, first, last = track_spans(labels, frames)
    member = np.searchsorted(ids, labels[tracked])
    slot_of = np.full(len(ids), -1, dtype=np.int64)
    slot_end = np.full(num_tracks, np.iinfo(np.int64).min // 2)
    for k in np.argsort(first, kind="stable"):  # one step per track, not per detection
        free = np.flatnonzero(slot_end < first[k] - max_gap)
        if len(free):
            slot_of[k] = free[np.argmin(slot_end[free])]
            slot_end[slot_of[k]] = last[k]
    out = np.full(len(labels), -1, dtype=np.int64)
    out[tracked] = slot_of[member]
    return out


def _solve_part(job: WindowJob, members: np.ndarray, frame_of: np.ndarray,
                tracks: int) -> PartOutcome:
    """Solve the window's problem over ``members`` (window detection indices, sorted) with
    ``tracks`` real tracks; labels are ``0..tracks−1`` or ``-1``.

    With warm-start labels (``job.warm``, another tracker's), MIQP solvers get them as a
    MIP start (:func:`window_slots`), and a part whose solver returns nothing feasible, or
    stops without a proven optimum at a worse objective, answers with them (``fallback``).
    """
    from qvision.solving.solve import solve

    settings = job.settings
    frames = frame_of[members] - frame_of[members[0]]
    position = np.full(len(frame_of), -1)
    position[members] = np.arange(len(members))
    triples = job.similarity
    a, b = position[triples[:, 0].astype(np.int64)], position[triples[:, 1].astype(np.int64)]
    inside = (a >= 0) & (b >= 0)
    # A sparse matrix, not (m, 3) rows: three pairs of three detections would read as a matrix.
    similarity = sp.coo_matrix((triples[inside, 2], (a[inside], b[inside])),
                               shape=(len(members), len(members)))
    pairs = np.column_stack([a[inside], b[inside], triples[inside, 2]])
    max_gap, beta = settings.max_gap, settings.beta
    warm = None if job.warm is None else window_slots(job.warm[members], frames, tracks, max_gap)
    if warm is not None:  # a start that meets the bound is optimal: no solver needed
        warm_objective = labelling_objective(warm, frames, pairs, beta, max_gap)
        if warm_objective <= objective_lower_bound(frames, pairs, beta, max_gap) + 1e-9:
            return PartOutcome(cut_unattracted(warm, frames, pairs, max_gap), warm_objective, "optimal",
                               fallback=False, variables=0, couplings=0, gap=0.0, certified=True)
    problem = ENCODINGS[settings.encoding](np.bincount(frames), similarity, tracks, max_gap=max_gap,
                                           beta=beta, allow_any_scores=settings.allow_any_scores,
                                           warm_start=warm)
    solution = solve(problem, solver=settings.solver, **settings.params)
    labels = solution.best.labels if solution.best is not None else np.full(len(members), -1)
    objective, status, fallback = solution.objective, solution.info.get("status"), False
    if warm is not None:  # MIQP solvers had it as a MIP start; samplers did not
        proven = status == "optimal"
        if objective is None or (not proven and warm_objective < objective - 1e-9):
            labels, objective, fallback = warm, warm_objective, True
    # Equally good answers differ by where unattracted pieces of a track sit: cut them apart,
    # so the tracks do not depend on the solver (the objective can only fall).
    labels = cut_unattracted(labels, frames, pairs, max_gap)
    if objective is not None:
        objective = labelling_objective(labels, frames, pairs, beta, max_gap)
    return PartOutcome(labels, objective, status, fallback, solution.program.num_variables,
                       int(solution.program.couplings.nnz), solution.info.get("gap"), certified=False)


def _solve_window(job: WindowJob) -> WindowOutcome:
    """Build and solve one window's problem (a top-level function, so pools can send it).

    With ``settings.components`` the window is solved as its parts (``job.parts``,
    :func:`attraction_components`),
    each with its densest frame's detections plus one tracks (at most ``job["tracks"]``);
    a lone detection needs no solver (a false positive when ``β < 0``). The record sums
    variables, couplings and objectives over the parts; its status is ``time_limit`` if
    any part stopped there, ``optimal`` if all were proven, else the other parts' statuses
    (``sampled`` where a sampler answered).
    """
    start = time.perf_counter()
    settings = job.settings
    frame_of = np.repeat(np.arange(len(job.counts)), job.counts)
    labels = np.full(len(frame_of), -1, dtype=np.int64)
    outcomes, objectives, next_track = [], [], 0
    for members in job.parts:
        if settings.components and len(members) == 1:
            objectives.append(min(settings.beta, 0.0))
            labels[members] = -1 if settings.beta < 0 else next_track
            next_track += settings.beta >= 0
            continue
        tracks = settings.tracks
        if settings.components:
            tracks = min(tracks, int(np.bincount(frame_of[members]).max()) + SPARE_TRACKS)
        outcome = _solve_part(job, members, frame_of, tracks)
        labels[members] = np.where(outcome.labels >= 0, outcome.labels + next_track, -1)
        next_track += int(outcome.labels.max(initial=-1)) + 1
        objectives.append(outcome.objective)
        outcomes.append(outcome)
    objective = None if None in objectives else float(sum(objectives))
    # The window is as good as its weakest part: proven only if every part is.
    statuses = {str(outcome.status) for outcome in outcomes} - {"optimal"}
    status = "time_limit" if "time_limit" in statuses else ", ".join(sorted(statuses)) or "optimal"
    gaps = [outcome.gap for outcome in outcomes if outcome.gap is not None]
    return WindowOutcome(
        job.index, labels, objective, status, fallback=any(o.fallback for o in outcomes),
        time=time.perf_counter() - start, components=len(job.parts), encoding=settings.encoding,
        certified=sum(o.certified for o in outcomes), largest=max(map(len, job.parts), default=0),
        variables=sum(o.variables for o in outcomes), couplings=sum(o.couplings for o in outcomes),
        gap=max(gaps) if gaps else None)


def track(frames, similarity, config: TrackingConfig | None = None, *, warm_start=None,
          allow_any_scores: bool = False, **options) -> SequenceTracking:
    """Track a sequence in overlapping windows.

    Parameters
    ----------
    frames : (N,) int array, or MOTData
        Frame of every detection, sorted.
    similarity : (m, 3) array of (a, b, score) or sparse (N, N)
        Pair scores over global detection indices.
    config : TrackingConfig, optional
        The run's options (:class:`~.config.TrackingConfig`); ``**options`` change some of
        them by name, and any other name is a parameter of the solver. This reads
        ``solver``, ``window``, ``max_gap`` (``Δf_max``; neighbouring windows overlap by
        this many frames), ``tracks`` (real tracks per window; default the densest frame's
        detections plus one, with ``components`` a cap on each part's), ``beta``,
        ``workers`` and ``scheduler`` (where windows run, see
        :func:`qvision.executors.executor`; ``workers=0`` in-process; by default windows
        are solved in-process until they have taken :data:`SERIAL_SECONDS`, and the rest in
        a pool of all cores), ``progress``, ``split``, ``components``, ``max_part`` and
        ``encoding`` (below).
    warm_start : (N,) int array, optional
        Another tracker's labels (``-1``: none); a window that ends without a proven optimum
        keeps whichever of the solver's incumbent and this start scores better, so a time
        limit never leaves a window empty (:func:`window_slots`).
    split (option)
        A window that stops at its time limit is solved again as two overlapping halves
        (:func:`split_window`), recursively, so the solver's budget sets the window sizes
        where the problem is hard; only a window too short to split keeps its time-limited
        answer. Its records say ``split_from`` (the frames of the window it came from).
    components (option)
        Solve each window as its independent parts (:mod:`.components`: detections joined
        by attracting pairs), which gives the same optimum with enough tracks and far
        smaller problems; ``False`` solves every window as one problem, as the thesis does.
    max_part (option)
        With ``components``, a window whose largest part has more detections than this is
        solved as two overlapping halves instead, recursively (records: ``split_from``), as
        long as it can be split: the solver's time grows steeply with a part's size.
    encoding (option)
        How parts become binary programs (:data:`ENCODINGS`, :func:`encoding_for`): by
        default the exclusion encoding for samplers (whose default multipliers are then its
        per-exclusion proof, one round) and the thesis' otherwise.

    Notes
    -----
    Each part's answer is cut where no attracting pair joins two pieces of a track
    (:func:`~.components.cut_unattracted`): such pieces score the same together or apart,
    and cut, the tracks do not depend on which solver found the optimum.

    A solver that declares a ``time_limit_parameter`` gets :data:`WINDOW_TIME_LIMIT`
    seconds per part (per window with ``components=False``) unless one is given, so one hard
    window cannot stall a sequence; such a window reports status ``time_limit`` and its
    incumbent. Other parameters the caller does not give come from the solver's profile
    :data:`SOLVER_PROFILE`. Windows without detections are skipped: tracks end before the
    gap and new ones start after it.
    """
    config, solver_params = tracking_options(options, config, function="track")
    settings, frames, triples, warm_start = _settings(frames, similarity, config, allow_any_scores,
                                                      warm_start, solver_params)
    planner = _Planner(frames, triples, warm_start, settings, config.max_part)
    plan = plan_windows(planner.num_frames, config.window, config.max_gap) if len(frames) else []
    pending = [job for lo, hi in plan for job in planner.sized_jobs(lo, hi)]
    solved = _solve_jobs(pending, planner, split=config.split, workers=config.workers,
                         scheduler=config.scheduler, progress=config.progress)
    labels, records = _stitch(solved, planner)
    return SequenceTracking(split_interrupted(labels, frames, config.max_gap), records)


def _settings(frames, similarity, config: TrackingConfig, allow_any_scores: bool, warm_start,
              solver_params: dict):
    """The run's checked inputs: settings shared by every window, frames, pair triples and
    the warm start; every refusal happens here, before a window is planned."""
    from qvision.plugins_api.registry import get_solver

    solver = config.solver
    solver_cls = get_solver(solver)
    solver_cls.resolve_parameters(solver_params)  # fail here, not in every worker
    limit = solver_cls.time_limit_parameter
    if limit is not None and limit not in solver_params:
        solver_params = {**solver_params, limit: WINDOW_TIME_LIMIT}
    solver_params = {**solver_cls.profile(SOLVER_PROFILE), **solver_params}
    encoding = encoding_for(solver, config.encoding)
    # A solver that cannot take the encoding's problems says so here, not in every worker.
    solver_cls.check_problem(ENCODINGS[encoding]([1], np.zeros((0, 3)), 1))
    frames = np.asarray(getattr(frames, "frames", frames), dtype=np.int64)
    if len(frames) and np.any(np.diff(frames) < 0):
        raise ValidationError("frames", "are not sorted", "sort detections by frame first")
    n = len(frames)
    triples = _as_triples(similarity, n)
    if warm_start is not None:
        warm_start = np.asarray(warm_start, dtype=np.int64)
        if warm_start.shape != (n,):
            raise ValidationError("warm_start", f"has shape {warm_start.shape}, expected ({n},)",
                                  "give one label per detection (-1 for none)")
    settings = PartSettings(solver, solver_params, encoding, config.tracks, config.max_gap, config.beta,
                            allow_any_scores, config.components)
    return settings, frames, triples, warm_start


class _Planner:
    """Window jobs of one sequence: a window's detections, pairs and parts."""

    def __init__(self, frames: np.ndarray, triples: np.ndarray, warm_start, settings: PartSettings,
                 max_part):
        n = len(frames)
        self.first = int(frames.min()) if n else 0
        self.num_frames = int(frames.max()) - self.first + 1 if n else 0
        self.local_frame = frames - self.first
        self.counts = np.bincount(self.local_frame, minlength=self.num_frames)
        if not settings.tracks:  # by default the densest frame's detections plus one
            settings = dataclasses.replace(settings, tracks=int(self.counts.max(initial=0)) + 1)
        self.triples, self.warm_start, self.settings, self.max_part = triples, warm_start, settings, max_part
        self.a, self.b = triples[:, 0].astype(np.int64), triples[:, 1].astype(np.int64)
        self.count = itertools.count()

    def job(self, lo: int, hi: int, split_from=None, reason=None) -> WindowJob | None:
        """The window ``[lo, hi)``, or ``None`` when it holds no detection."""
        members = np.flatnonzero((self.local_frame >= lo) & (self.local_frame < hi))
        if not len(members):
            return None
        position = np.full(len(self.local_frame), -1)
        position[members] = np.arange(len(members))
        inside = (position[self.a] >= 0) & (position[self.b] >= 0)
        local = np.column_stack([position[self.a[inside]], position[self.b[inside]], self.triples[inside, 2]])
        parts = (attraction_components(self.local_frame[members] - lo, local, self.settings.max_gap)
                 if self.settings.components else [np.arange(len(members))])
        return WindowJob(next(self.count), (lo, hi), (lo + self.first, hi - 1 + self.first), members,
                         self.counts[lo:hi], parts, local,
                         None if self.warm_start is None else self.warm_start[members], self.settings,
                         split_from, reason)

    def sized_jobs(self, lo: int, hi: int, split_from=None) -> list[WindowJob]:
        """The window's job, or its halves' (recursively) while a part is over ``max_part``."""
        job = self.job(lo, hi, split_from, "part_size" if split_from else None)
        if job is None:
            return []
        too_large = self.settings.components and max(map(len, job.parts)) > self.max_part
        spans = split_window(lo, hi, self.settings.max_gap) if too_large else None
        if spans is None:
            return [job]
        return [part for span in spans for part in self.sized_jobs(*span, split_from or job.frames)]

    def halves(self, job: WindowJob) -> list[WindowJob]:
        """The two halves of a window that stopped at its time limit (none if it cannot split)."""
        spans = split_window(*job.span, self.settings.max_gap) or ()
        return [half for half in (self.job(*span, split_from=job.frames, reason="time_limit")
                                  for span in spans) if half is not None]


def _solve_jobs(pending: list[WindowJob], planner: _Planner, *, split: bool, workers, scheduler,
                progress: bool) -> list[tuple[WindowJob, WindowOutcome]]:
    """Every job solved, in span order; a window at its time limit is replaced by its halves
    (``split``). By default (``workers=None``, no scheduler) windows run in this process until
    they have taken :data:`SERIAL_SECONDS`, and the rest in a pool: starting one costs more
    than a short sequence takes to solve."""
    from qvision.executors import SerialExecutor, executor
    from qvision.progress import progress_bar

    solved: list[tuple[WindowJob, WindowOutcome]] = []
    serial_budget = SERIAL_SECONDS if workers is None and scheduler is None else 0.0
    with progress_bar(total=len(pending), desc=f"windows ({planner.settings.solver})", unit="window",
              disable=not progress) as bar, ExitStack() as stack:
        pool, spent = None, 0.0
        while pending:  # rounds: the windows of a round, then the halves of those that stopped
            halves: list[WindowJob] = []
            queue = list(pending)
            while queue:
                if pool is None and spent < serial_budget:
                    began = time.perf_counter()
                    finished = list(SerialExecutor().map_unordered(_solve_window, [queue.pop(0)]))
                    spent += time.perf_counter() - began
                else:
                    if pool is None:
                        pool = stack.enter_context(executor(workers, scheduler, jobs=len(queue)))
                    finished, queue = pool.map_unordered(_solve_window, queue), []
                for job, outcome in finished:
                    if isinstance(outcome, BaseException):
                        raise WindowError(f"window {job.index} (frames {job.frames[0]}–"
                                          f"{job.frames[1]}) failed: {type(outcome).__name__}: "
                                          f"{outcome}") from outcome
                    parts = planner.halves(job) if split and outcome.status == "time_limit" else []
                    if parts:
                        halves += parts
                        bar.total += len(parts)
                        bar.refresh()
                    else:
                        solved.append((job, outcome))
                    bar.update(1)
            pending = halves
    solved.sort(key=lambda pair: pair[0].span)
    return solved


def _stitch(solved: list[tuple[WindowJob, WindowOutcome]], planner: _Planner
            ) -> tuple[np.ndarray, list[WindowRecord]]:
    """Global labels from the windows' own (eq. 6.21 on the detections each shares with the
    windows before it), and each window's record."""
    local_frame = planner.local_frame
    labels = np.full(len(local_frame), -1, dtype=np.int64)
    next_id = 0
    owned_until = 0  # frames before this already carry labels from an earlier window
    records = []
    for job, outcome in solved:
        members, local = job.members, outcome.labels
        shared = local_frame[members] < owned_until
        mapping = stitch(labels[members[shared]], local[shared])
        for t in np.unique(local[local >= 0]):
            if int(t) not in mapping:
                mapping[int(t)] = next_id
                next_id += 1
        fresh = members[~shared]
        labels[fresh] = [mapping[int(t)] if t >= 0 else -1 for t in local[~shared]]
        owned_until = int(local_frame[members].max(initial=-1)) + 1 if len(members) else owned_until
        records.append(WindowRecord(
            job.frames, int(len(members)), planner.settings.tracks, outcome.variables,
            outcome.couplings, outcome.gap, outcome.objective, outcome.status, outcome.fallback,
            outcome.time, int(shared.sum()), outcome.components, outcome.largest, outcome.certified,
            outcome.encoding, job.split_from, job.split_reason))
    return labels, records
