"""From a game to robot ids: costs, the optimisation (whole or in time windows), MPIR."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from qvision.errors import ValidationError

from .features import CostTerms, build_costs
from .game import Game
from .model import TrackletAssignment

__all__ = ["solve_windowed", "identify", "IdentifyOutput"]


def _robots_of(solution, count: int) -> np.ndarray:
    """The decoded robots of a solution, or every tracklet unassigned if none is feasible."""
    return solution.best.robot if solution.feasible else np.full(count, -1)


def solve_windowed(problem: TrackletAssignment, solver: str = "scip", *, window: int = 1000,
                   overlap: int = 300, progress=None, **params) -> tuple[np.ndarray, list[dict]]:
    """Solve ``problem`` in time windows: tracklets are taken in blocks of ``window``
    frames by their first frame; each block is solved together with the tracklets starting
    in the next ``overlap`` frames (look-ahead, decided later), given every earlier decision
    (:meth:`TrackletAssignment.restricted`). Returns the robot of every tracklet and one
    record per window (status, objective, seconds).

    For solvers whose size is limited (a gurobipy licence's 200 quadratic variables) or
    whose quality falls with size (samplers), and for games SCIP cannot close whole.
    """
    import qvision

    if window < 1 or overlap < 0:
        raise ValidationError("window/overlap", f"are {window}/{overlap}", "use window >= 1 and overlap >= 0")
    start = np.array([f[0] for f in problem.frames])
    robot = np.full(problem.num_tracklets, -1)
    records = []
    blocks = range(int(start.min()) // window * window, int(start.max()) + 1, window)
    for w0 in blocks:
        core = (start >= w0) & (start < w0 + window)
        if not core.any():
            continue
        keep = np.flatnonzero((start >= w0) & (start < w0 + window + overlap))
        sub = problem.restricted(keep, robot)
        began = time.perf_counter()
        solution = qvision.solve(sub, solver=solver, **params)
        answer = _robots_of(solution, len(keep))
        decided = core[keep]
        robot[keep[decided]] = answer[decided]
        records.append({"start": int(w0), "tracklets": int(decided.sum()), "variables": sub.num_variables,
                        "status": solution.result.info.get("status"), "objective": solution.objective,
                        "seconds": time.perf_counter() - began})
        if progress is not None:
            progress.update(1)
    return robot, records


@dataclass
class IdentifyOutput:
    """Robots of a game's tracklets and how they were found."""

    robot: np.ndarray
    objective: float
    seconds: float
    variables: int
    couplings: int
    status: str
    windows: list[dict] = field(default_factory=list)
    mpir: float | None = None


def identify(game: Game, *, solver: str = "scip", weights=None, offset=None, terms=None,
             penalties: bool = True, window: int | None = None, overlap: int = 300,
             costs: CostTerms | None = None, scorer=None, progress=None, **params) -> IdentifyOutput:
    """Assign every tracklet of ``game`` to a robot (thesis 5.2); MPIR where the game has
    ground truth. ``weights``/``offset`` default to the shipped ones; ``terms`` keeps a
    subset of the cost terms (ablation); ``window`` solves in time windows. Parameters not
    given come from the solver's ``"assignment-windows"`` profile (:meth:`qvision.Solver.profile`:
    scip's linearised form closes this family's windows about twice as fast)."""
    import qvision

    from .metrics import MPIRScorer
    from .weights import shipped_weights

    if weights is None:
        weights, default_offset = shipped_weights()
        if terms is not None:  # an ablation without tuned weights: renormalise what is left
            weights = {k: v for k, v in weights.items() if k in terms}
            total = sum(weights.values()) or 1.0
            weights = {k: v / total for k, v in weights.items()}
        offset = default_offset if offset is None else offset
    params = {**qvision.get_solver(solver).profile("assignment-windows"), **params}
    costs = costs or build_costs(game)
    problem = TrackletAssignment.from_costs(costs, weights, offset, terms=terms, penalties=penalties)
    began = time.perf_counter()
    if window is None:
        solution = qvision.solve(problem, solver=solver, **params)
        robot, program = _robots_of(solution, problem.num_tracklets), solution.program
        status, windows = str(solution.result.info.get("status")), []
    else:
        robot, windows = solve_windowed(problem, solver, window=window, overlap=overlap, progress=progress, **params)
        status = ", ".join(sorted({str(w["status"]) for w in windows}))
        program = problem.compile()  # for its size only; the windows compiled their own
    seconds = time.perf_counter() - began
    score = None
    if game.truth is not None:
        score = (scorer or MPIRScorer(game)).score_tracklets(robot)
    return IdentifyOutput(robot, problem.energy_of(robot), seconds, program.num_variables,
                          int(program.couplings.nnz), status, windows, score)
