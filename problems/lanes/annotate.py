"""Annotating many trajectories: files in and out, any solver, metrics against truth.

Trajectory file (JSON)::

    {"trajectories": [{"id": "t0", "positions": [[x, y], ...],
                       "actions": ["cruise", ...],      # optional truth, one per sample
                       "segments": ["r3l0p1", ...]}]}   # optional truth

Positions are metres in the map's frame, 10 Hz, in time order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qvision.errors import ValidationError
from qvision.files import read_json, write_text_atomic

from .actions import (
    action_probabilities,
    block_sequences,
    extract_actions,
    likely_sequences,
    ordered_sequence,
    path_posterior,
)
from .generator import ACTIONS, Trajectory
from .lanemap import LaneMap
from .model import LaneAssignment

__all__ = ["read_trajectories", "write_trajectories", "annotate_one", "annotate_all", "action_metrics",
           "Annotated"]


def write_trajectories(path: str | Path, trajectories: list[Trajectory]) -> Path:
    rows = [{"id": f"t{k}", "positions": t.positions.round(4).tolist(),
             "actions": [ACTIONS[a] for a in t.actions], "segments": list(t.segments)}
            for k, t in enumerate(trajectories)]
    path = Path(path)
    write_text_atomic(path, json.dumps({"trajectories": rows}))
    return path


def read_trajectories(path: str | Path) -> list[dict[str, Any]]:
    """Rows ``{"id", "positions" (T, 2) array, "actions" (T,) indices or None}``."""
    path = Path(path)
    data = read_json(path, "trajectories", "give a trajectory JSON file (see qvision.problems.lanes.annotate)")
    if not isinstance(data, dict) or not isinstance(data.get("trajectories"), list):
        raise ValidationError("trajectories", f"{path} has no \"trajectories\" list",
                              "see the format in qvision.problems.lanes.annotate")
    rows = []
    for k, row in enumerate(data["trajectories"]):
        if not isinstance(row, dict) or "positions" not in row:
            raise ValidationError("trajectories", f"entry {k} of {path} has no positions",
                                  "give each trajectory a \"positions\" list of [x, y]")
        actions = row.get("actions")
        if actions is not None:
            unknown = sorted(set(actions) - set(ACTIONS))
            if unknown:
                raise ValidationError("trajectories", f"entry {k} names actions {unknown}", f"use {', '.join(ACTIONS)}")
            actions = np.array([ACTIONS.index(a) for a in actions])
        rows.append({"id": str(row.get("id", k)), "positions": row["positions"], "actions": actions})
    return rows


@dataclass
class Annotated:
    """One trajectory's annotation, or the reason it has none."""

    id: str
    actions: np.ndarray | None = None
    segments: list = field(default_factory=list)
    valid: bool = False
    likely: list = field(default_factory=list)
    probabilities: np.ndarray | None = None
    error: str | None = None
    blocks: list = field(default_factory=list)   # eq. 2.5-2.7 on the action probabilities

    def to_dict(self) -> dict[str, Any]:
        if self.error:
            return {"id": self.id, "error": self.error}
        return {"id": self.id, "segments": self.segments, "actions": [ACTIONS[a] for a in self.actions],
                "valid": self.valid, "ordered": list(ordered_sequence(self.actions)),
                "likely": [{"sequence": list(seq), "probability": p} for seq, p in self.likely],
                "blocks": [{"sequence": list(seq), "score": p} for seq, p in self.blocks]}


def _problem(lane_map: LaneMap, row: dict, problem_params) -> LaneAssignment | Annotated:
    """The row's problem, or its annotation saying why there is none (off the map, NaN)."""
    try:
        return LaneAssignment(lane_map, row["positions"], **(problem_params or {}))
    except ValidationError as error:
        return Annotated(row["id"], error=str(error))


def _annotation(problem: LaneAssignment, row: dict, choice, top: int, paths: int) -> Annotated:
    """The actions of the decoded path ``choice``, with the posterior over the best ``paths``."""
    annotation = extract_actions(problem, choice)
    path = problem.decode(problem.encode(choice))
    posterior = path_posterior(problem, paths) if paths else []
    likely = likely_sequences(problem, top, posterior=posterior) if top and paths else []
    probabilities = action_probabilities(problem, posterior=posterior)[0] if paths else None
    blocks = block_sequences(probabilities, top) if top and probabilities is not None else []
    return Annotated(row["id"], annotation.actions, path.segments, annotation.valid, likely, probabilities,
                     blocks=blocks)


def annotate_one(lane_map: LaneMap, row: dict, *, solver: str = "viterbi", top: int = 3,
                 paths: int = 10, problem_params=None, **solver_params) -> Annotated:
    """Decode one trajectory with ``solver`` and read its actions; a trajectory the
    problem refuses (off the map, NaN) comes back with ``error`` set, not raised."""
    import qvision

    problem = _problem(lane_map, row, problem_params)
    if isinstance(problem, Annotated):
        return problem
    if solver == "viterbi":  # the same answer as qvision.solve(..., "viterbi"), without compiling
        choice = problem.chain().viterbi()[0]
    else:
        solution = qvision.solve(problem, solver=solver, **solver_params)
        sample = solution.best_sample
        choice = None if sample is None else problem.choices(sample)[0]
        if choice is None:
            return Annotated(row["id"], error=f"{solver} returned no path with one segment per sample")
    return _annotation(problem, row, choice, top, paths)


ANNOTATE_BATCH = 500  # trajectories decoded together by the batched Viterbi


def annotate_all(lane_map: LaneMap, rows: list[dict], *, progress: bool = True, solver: str = "viterbi",
                 top: int = 3, paths: int = 10, problem_params=None, **solver_params) -> list[Annotated]:
    """:func:`annotate_one` over ``rows``; with ``viterbi`` the paths of a batch of
    trajectories are decoded at once (:func:`qvision.program.chain.viterbi_many`), the same paths."""
    from qvision.program.chain import viterbi_many
    from qvision.progress import progress_bar

    out: list[Annotated] = []
    with progress_bar(total=len(rows), desc="annotating", unit="trajectory", disable=not progress) as bar:
        if solver != "viterbi":
            for row in rows:
                out.append(annotate_one(lane_map, row, solver=solver, top=top, paths=paths,
                                        problem_params=problem_params, **solver_params))
                bar.update()
            return out
        for first in range(0, len(rows), ANNOTATE_BATCH):
            batch = rows[first:first + ANNOTATE_BATCH]
            problems = [_problem(lane_map, row, problem_params) for row in batch]
            decodable = [p for p in problems if not isinstance(p, Annotated)]
            choices = iter(viterbi_many([p.chain() for p in decodable])[0])
            for row, problem in zip(batch, problems):  # a refused row is its Annotated already
                out.append(problem if isinstance(problem, Annotated) else
                           _annotation(problem, row, next(choices)[:problem.num_steps], top, paths))
                bar.update()
    return out


def action_metrics(truth: list[np.ndarray], annotated: list[Annotated]) -> dict[str, Any]:
    """Per-step accuracy, per-class AP (scores: the action posteriors over the best paths)
    and the share of trajectories with a valid path, over trajectories that have truth and
    an annotation."""
    pairs = [(t, a) for t, a in zip(truth, annotated) if t is not None and a.error is None]
    if not pairs:
        return {"trajectories": 0}
    y = np.concatenate([t for t, _ in pairs])
    predicted = np.concatenate([a.actions for _, a in pairs])
    out: dict[str, Any] = {"trajectories": len(pairs), "steps": int(len(y)),
                           "step_accuracy": float(np.mean(y == predicted)),
                           "valid_share": float(np.mean([a.valid for _, a in pairs]))}
    if all(a.probabilities is not None for _, a in pairs):
        # here: 1.4 s of import a run without scores skips
        from sklearn.metrics import average_precision_score

        scores = np.vstack([a.probabilities for _, a in pairs])
        out["average_precision"] = {name: float(average_precision_score(y == c, scores[:, c]))
                                    if (y == c).any() else None for c, name in enumerate(ACTIONS)}
    return out
