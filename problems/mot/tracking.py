"""Tracking whole sequences: windows solved independently, neighbours stitched (6.3.2)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from qvision.errors import QvisionError, ValidationError

from .model import DEFAULT_MAX_GAP, FrameAssignmentMOT, split_interrupted
from .stitching import TrackStitching

__all__ = ["SequenceTracking", "plan_windows", "split_window", "track", "window_slots",
           "WINDOW_TIME_LIMIT", "WindowError", "DEFAULT_WINDOW"]

# Seconds per window for solvers that take a time limit, unless the caller gives one. A
# window that stops there is split in two (see ``track``): hardness, not size, makes the
# slow windows (on synthetic crowds of 20 walkers, one window of 34 took SCIP 15.7 s and
# the rest at most 2.1 s, windows of the same size among them), and halves close quickly.
WINDOW_TIME_LIMIT = 10.0
# Frames per window. On TUD-Campus noisy ground truth, windows of 20 frames took SCIP up
# to 40 s each (one stopped at 60 s); windows of 10 closed in at most 4 s at the same IDF1
# on tracker-output detections (62.1 vs 59.6).
DEFAULT_WINDOW = 10


class WindowError(QvisionError, RuntimeError):
    """A window's solve failed; the message names the window and the cause."""


@dataclass
class SequenceTracking:
    """Global tracks of a sequence.

    Attributes
    ----------
    labels : (N,) int array — global track of every detection, ``-1`` for a false positive.
    windows : list of dict — per window: frames, detections, tracks, variables, couplings,
        objective, status, gap (MIQP solvers' relative gap), fallback, time, split_from
        (the frames of the window that stopped at its time limit and was split, or None).
    """

    labels: np.ndarray
    windows: list[dict[str, Any]] = field(default_factory=list)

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
    ids, member = np.unique(labels[tracked], return_inverse=True)
    first = np.full(len(ids), np.iinfo(np.int64).max)
    last = np.full(len(ids), np.iinfo(np.int64).min)
    np.minimum.at(first, member, frames[tracked])
    np.maximum.at(last, member, frames[tracked])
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


def _solve_window(job: dict[str, Any]) -> dict[str, Any]:
    """Build and solve one window's problem (a top-level function, so pools can send it).

    With a warm start (``job["warm"]``: slot labels from another tracker), MIQP solvers get it
    as a MIP start, and a window whose solver returns nothing feasible, or stops without a
    proven optimum at a worse objective, answers with the warm start (``fallback``).
    """
    import time

    from qvision.solve import solve

    warm = job.get("warm")
    problem = FrameAssignmentMOT(job["counts"], job["similarity"], job["tracks"],
                                 max_gap=job["max_gap"], beta=job["beta"],
                                 allow_any_scores=job["allow_any_scores"], warm_start=warm)
    start = time.perf_counter()
    solution = solve(problem, solver=job["solver"], **job["params"])
    labels = solution.best.labels if solution.best is not None else np.full(problem.num_detections, -1)
    objective, status, fallback = solution.objective, solution.info.get("status"), False
    if warm is not None:  # MIQP solvers had it as a MIP start; samplers did not
        warm_objective = float(solution.program.objective(solution.program.warm_start)[0])
        proven = status == "optimal"
        if objective is None or (not proven and warm_objective < objective - 1e-9):
            labels, objective, fallback = problem.tracking_from_labels(warm).labels, warm_objective, True
    return {"index": job["index"], "labels": labels, "objective": objective,
            "status": status, "fallback": fallback, "time": time.perf_counter() - start,
            "variables": solution.program.num_variables,
            "couplings": int(solution.program.couplings.nnz), "gap": solution.info.get("gap")}


def track(frames, similarity, *, solver: str = "scip", window: int = DEFAULT_WINDOW,
          max_gap: int = DEFAULT_MAX_GAP,
          tracks: int | None = None, beta: float = -0.1, allow_any_scores: bool = False,
          workers: int | None = None, scheduler: str | None = None, progress: bool = True,
          warm_start=None, split: bool = True, **solver_params) -> SequenceTracking:
    """Track a sequence in overlapping windows.

    Parameters
    ----------
    frames : (N,) int array, or MOTData
        Frame of every detection, sorted.
    similarity : (m, 3) array of (a, b, score) or sparse (N, N)
        Pair scores over global detection indices.
    solver : str
        Any registered solver; ``**solver_params`` go to it.
    window : int
        Frames per window.
    max_gap : int
        ``Δf_max``; neighbouring windows overlap by this many frames.
    tracks : int, optional
        Real tracks per window; default: the densest frame's detections plus one.
    workers, scheduler
        Where windows run (see :func:`qvision.executors.executor`); ``workers=0`` in-process.
    warm_start : (N,) int array, optional
        Another tracker's labels (``-1``: none); a window that ends without a proven optimum
        keeps whichever of the solver's incumbent and this start scores better, so a time
        limit never leaves a window empty (:func:`window_slots`).
    split : bool
        A window that stops at its time limit is solved again as two overlapping halves
        (:func:`split_window`), recursively, so the solver's budget sets the window sizes
        where the problem is hard; only a window too short to split keeps its time-limited
        answer. Its records say ``split_from`` (the frames of the window it came from).

    A solver that declares ``time_limit`` gets :data:`WINDOW_TIME_LIMIT` seconds per window
    unless one is given, so one hard window cannot stall a sequence; such a window reports
    status ``time_limit`` and its incumbent. Windows without detections are skipped: tracks
    end before the gap and new ones start after it.
    """
    from tqdm import tqdm

    from qvision.executors import executor
    from qvision.registry import get_solver

    solver_cls = get_solver(solver)
    solver_cls.resolve_parameters(solver_params)  # fail here, not in every worker
    if "time_limit" in solver_cls.declared_parameters() and "time_limit" not in solver_params:
        solver_params = {**solver_params, "time_limit": WINDOW_TIME_LIMIT}

    frames = np.asarray(getattr(frames, "frames", frames), dtype=np.int64)
    if len(frames) and np.any(np.diff(frames) < 0):
        raise ValidationError("frames", "are not sorted", "sort detections by frame first")
    n = len(frames)
    first = int(frames.min()) if n else 0
    num_frames = int(frames.max()) - first + 1 if n else 0
    local_frame = frames - first
    triples = _as_triples(similarity, n)
    if warm_start is not None:
        warm_start = np.asarray(warm_start, dtype=np.int64)
        if warm_start.shape != (n,):
            raise ValidationError("warm_start", f"has shape {warm_start.shape}, expected ({n},)",
                                  "give one label per detection (-1 for none)")
    counts_all = np.bincount(local_frame, minlength=num_frames)
    tracks = tracks or int(counts_all.max(initial=0)) + 1

    a, b = triples[:, 0].astype(np.int64), triples[:, 1].astype(np.int64)
    count = itertools.count()

    def window_job(lo: int, hi: int, split_from=None) -> dict[str, Any] | None:
        members = np.flatnonzero((local_frame >= lo) & (local_frame < hi))
        if not len(members):
            return None
        position = np.full(n, -1)
        position[members] = np.arange(len(members))
        inside = (position[a] >= 0) & (position[b] >= 0)
        local = np.column_stack([position[a[inside]], position[b[inside]], triples[inside, 2]])
        return {"index": next(count), "span": (lo, hi), "split_from": split_from,
                "members": members, "counts": counts_all[lo:hi],
                "similarity": local, "tracks": tracks, "max_gap": max_gap, "beta": beta,
                "allow_any_scores": allow_any_scores, "solver": solver,
                "params": solver_params, "frames": (lo + first, hi - 1 + first),
                "warm": None if warm_start is None else
                window_slots(warm_start[members], local_frame[members] - lo, tracks, max_gap)}

    plan = plan_windows(num_frames, window, max_gap) if n else []
    pending = [job for job in (window_job(lo, hi) for lo, hi in plan) if job is not None]
    solved: list[tuple[dict, dict]] = []
    with tqdm(total=len(pending), desc=f"windows ({solver})", unit="window",
              disable=not progress) as bar, executor(workers, scheduler) as pool:
        while pending:  # rounds: the windows of a round, then the halves of those that stopped
            halves = []
            for job, outcome in pool.map_unordered(_solve_window, pending):
                if isinstance(outcome, BaseException):
                    raise WindowError(f"window {job['index']} (frames {job['frames'][0]}–"
                                      f"{job['frames'][1]}) failed: {type(outcome).__name__}: "
                                      f"{outcome}") from outcome
                spans = split_window(*job["span"], max_gap) if split and outcome["status"] == "time_limit" else None
                parts = [window_job(*span, split_from=job["frames"]) for span in spans or ()]
                parts = [part for part in parts if part is not None]
                if parts:
                    halves += parts
                    bar.total += len(parts)
                    bar.refresh()
                else:
                    solved.append((job, outcome))
                bar.update(1)
            pending = halves
    solved.sort(key=lambda pair: pair[0]["span"])

    labels = np.full(n, -1, dtype=np.int64)
    next_id = 0
    owned_until = 0  # frames before this already carry labels from an earlier window
    windows = []
    for job, outcome in solved:
        members, local = job["members"], outcome["labels"]
        shared = local_frame[members] < owned_until
        mapping = TrackStitching(labels[members[shared]], local[shared]).match().pairs
        for t in np.unique(local[local >= 0]):
            if int(t) not in mapping:
                mapping[int(t)] = next_id
                next_id += 1
        fresh = members[~shared]
        labels[fresh] = [mapping[int(t)] if t >= 0 else -1 for t in local[~shared]]
        owned_until = int(local_frame[members].max(initial=-1)) + 1 if len(members) else owned_until
        windows.append({"frames": job["frames"], "detections": int(len(members)),
                        "tracks": tracks, "variables": outcome["variables"],
                        "couplings": outcome["couplings"], "gap": outcome["gap"],
                        "objective": outcome["objective"], "status": outcome["status"],
                        "fallback": outcome.get("fallback", False),
                        "time": outcome["time"], "stitched": int(shared.sum()),
                        "split_from": job["split_from"]})
    return SequenceTracking(split_interrupted(labels, frames, max_gap), windows)
