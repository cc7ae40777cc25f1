"""What the windowed tracker passes between planning, solving and stitching: typed records.

A run plans :class:`WindowJob` values (one window's detections, its independent parts and
the settings every window of the run shares, :class:`PartSettings`), solves each into a
:class:`WindowOutcome` (from one :class:`PartOutcome` per part), and stitches the outcomes
into global tracks, keeping a :class:`WindowRecord` per window for the report.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PartSettings", "WindowJob", "PartOutcome", "WindowOutcome", "WindowRecord"]


@dataclass(frozen=True)
class PartSettings:
    """What every window of one run shares: the solver, its parameters and the model's."""

    solver: str
    params: dict[str, Any]
    encoding: str              # "thesis" or "exclusion" (tracking.ENCODINGS)
    tracks: int | None         # real tracks per part, at most (None: the planner's default)
    max_gap: int
    beta: float
    allow_any_scores: bool
    components: bool           # solve each window as its independent parts


@dataclass(frozen=True)
class WindowJob:
    """One window to solve: a top-level value, so a process pool can send it."""

    index: int
    span: tuple[int, int]              # [lo, hi) in frames from the sequence's first
    frames: tuple[int, int]            # first and last frame, as the input numbers them
    members: np.ndarray                # the window's detections (global indices, sorted)
    counts: np.ndarray                 # detections per frame of the window
    parts: list[np.ndarray]            # independent parts, as window detection indices
    similarity: np.ndarray             # (m, 3) pairs over window detection indices
    warm: np.ndarray | None            # another tracker's labels of the members
    settings: PartSettings
    split_from: tuple[int, int] | None = None  # frames of the window this one halves
    split_reason: str | None = None    # "time_limit" or "part_size"


@dataclass(frozen=True)
class PartOutcome:
    """One part's answer: labels ``0..tracks−1`` (``-1``: false positive)."""

    labels: np.ndarray
    objective: float | None
    status: str | None
    fallback: bool                     # the warm start was kept over the solver's answer
    variables: int
    couplings: int
    gap: float | None
    certified: bool                    # the warm start met the lower bound: no solver ran


@dataclass(frozen=True)
class WindowOutcome:
    """A window's answer, summed over its parts."""

    index: int
    labels: np.ndarray
    objective: float | None
    status: str
    fallback: bool
    time: float
    components: int
    encoding: str
    certified: int
    largest: int
    variables: int
    couplings: int
    gap: float | None


@dataclass(frozen=True)
class WindowRecord:
    """What the report says of one window once it is stitched in.

    ``status`` is ``time_limit`` if any part stopped there, ``optimal`` if every part was
    proven, else the parts' other statuses; ``gap`` the largest MIQP gap; ``certified`` the
    parts whose warm start met the objective's lower bound; ``stitched`` the detections
    shared with the window before; ``split_from`` and ``split_reason`` say which window
    this one halves and why.
    """

    frames: tuple[int, int]
    detections: int
    tracks: int
    variables: int
    couplings: int
    gap: float | None
    objective: float | None
    status: str
    fallback: bool
    time: float
    stitched: int
    components: int
    largest: int
    certified: int
    encoding: str
    split_from: tuple[int, int] | None
    split_reason: str | None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
