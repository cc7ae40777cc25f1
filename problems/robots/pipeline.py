"""From a game to robot ids: costs, the optimisation (whole, in time windows, or both
within a time budget with a certified gap), MPIR."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from qvision.errors import ValidationError

from .defaults import (
    AUTO_BUDGET,
    AUTO_OVERLAP,
    AUTO_WINDOW,
    AUTO_WINDOW_SHARE,
    SOLVER_SETUP_SECONDS,
    SPLIT_UNCUT_SHARE,
)
from .features import CostSettings, CostTerms, build_costs, field_trajectories
from .game import Game
from .model import TrackletAssignment
from .splitting import SplitGame, cut_at_jersey_changes, split_costs

__all__ = ["solve_windowed", "solve_from", "solve_certified", "identify", "IdentifyOutput", "AUTO_BUDGET"]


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


def _certified_gap(status, energy: float, bound) -> float | None:
    """The answer's relative gap to the solver's dual bound: 0 when proven optimal, None
    without a bound."""
    from qvision.plugins_api.miqp import relative_gap

    return 0.0 if status == "optimal" else relative_gap(energy, bound)


def solve_from(problem: TrackletAssignment, start: np.ndarray, solver: str = "scip", *,
               budget: float | None = None, **params) -> tuple[np.ndarray, dict]:
    """The whole program solved from the answer ``start`` (a robot per tracklet, given to
    the solver as a MIP start), within ``budget`` seconds where the solver has a time limit;
    the better of the two answers. Returns the robots and a record: ``status`` (the
    solve's), ``gap`` (the answer's relative gap to the solver's bound; 0 when proven),
    ``bound``, ``whole_seconds``, ``variables``, ``couplings``."""
    import qvision

    began = time.perf_counter()
    limit = qvision.get_solver(solver).time_limit_parameter
    program = problem.compile()
    program.warm_start = problem.encode(start)
    if budget is not None and limit:
        # the time left, less what a solver spends around its limit (setup, presolve, the model)
        params = {**params, limit: max(1.0, budget - (time.perf_counter() - began) - SOLVER_SETUP_SECONDS)}
    solution = qvision.solve(program, solver=solver, **params)
    info = solution.result.info
    robot = np.asarray(start)
    found = problem.decode(solution.best_sample).robot if solution.feasible else None
    if found is not None and problem.energy_of(found) < problem.energy_of(robot):
        robot = found
    bound = info.get("bound")
    return robot, {"status": info.get("status"), "gap": _certified_gap(info.get("status"), problem.energy_of(robot), bound),
                   "bound": bound, "whole_seconds": info.get("wall_time"), "variables": program.num_variables,
                   "couplings": int(program.couplings.nnz)}


def solve_certified(problem: TrackletAssignment, solver: str = "scip", *, budget: float = AUTO_BUDGET,
                    window: int = AUTO_WINDOW, overlap: int = AUTO_OVERLAP, progress=None,
                    **params) -> tuple[np.ndarray, dict]:
    """The whole game's answer with a certificate, within ``budget`` seconds: time windows
    first (each with an equal share of half the budget), then the whole program solved from
    their answer (:func:`solve_from`) with the time left, whose dual bound certifies the
    better of the two answers. Returns the robots and :func:`solve_from`'s record with the
    ``windows``.

    For solvers with a time limit and a bound (``scip``, ``gurobi``); others solve whole."""
    import qvision

    began = time.perf_counter()
    limit = qvision.get_solver(solver).time_limit_parameter
    start = np.array([f[0] for f in problem.frames])
    count = max(1, len(range(int(start.min()) // window * window, int(start.max()) + 1, window)))
    per_window = {limit: max(1.0, AUTO_WINDOW_SHARE * budget / count)} if limit and limit not in params else {}
    robot, windows = solve_windowed(problem, solver, window=window, overlap=overlap, progress=progress,
                                    **params, **per_window)
    robot, record = solve_from(problem, robot, solver, budget=budget - (time.perf_counter() - began), **params)
    return robot, {**record, "windows": windows}


@dataclass
class IdentifyOutput:
    """Robots of a game's tracklets and how they were found (``gap``: the answer's
    certified relative gap, where a bound is known; 0 when proven optimal)."""

    robot: np.ndarray
    objective: float
    seconds: float
    variables: int
    couplings: int
    status: str
    windows: list[dict] = field(default_factory=list)
    mpir: float | None = None
    gap: float | None = None
    pieces: object = None  # the SplitGame whose pieces ``robot`` names, when cut (split or jersey cuts)
    jersey_cuts: int = 0  # of the cuts, those where a tracklet's jersey turned team

    def solved_game(self, game: Game) -> Game:
        """The game whose tracklets ``robot`` names: ``game``, or its pieces when cut."""
        return game if self.pieces is None else self.pieces.game


def _shipped(terms, offset):
    """The shipped weights (renormalised over ``terms`` for an ablation without tuned
    weights) and offset (``offset`` where given)."""
    from .weights import shipped_weights

    weights, default_offset = shipped_weights()
    if terms is not None:
        weights = {k: v for k, v in weights.items() if k in terms}
        total = sum(weights.values()) or 1.0
        weights = {k: v / total for k, v in weights.items()}
    return weights, default_offset if offset is None else offset


def _cut_jerseys(game: Game, costs):
    """``(game to solve, SplitGame or None)``: the game cut where a jersey turns team."""
    jersey = cut_at_jersey_changes(game)
    if not jersey.cuts:
        return game, None
    if costs is not None and costs.unary["loc"].shape[1] != jersey.game.tracklets.num_tracklets:
        raise ValidationError("costs", f"are for {costs.unary['loc'].shape[1]} tracklets, but the jersey "
                              f"turns team on some: the cut game has {jersey.game.tracklets.num_tracklets}",
                              "build them for cut_at_jersey_changes(game).game, or pass jersey_cuts=False")
    return jersey.game, jersey


def identify(game: Game, *, solver: str = "scip", weights=None, offset=None, terms=None,
             penalties: bool = True, window: int | str | None = "auto", overlap: int | None = None,
             budget: float = AUTO_BUDGET, costs: CostTerms | None = None, scorer=None, progress=None,
             split: bool = False, cut_cost: float | None = None, settings: CostSettings | None = None,
             jersey_cuts: bool = True, **params) -> IdentifyOutput:
    """Assign every tracklet of ``game`` to a robot (thesis 5.2); MPIR where the game has
    ground truth. ``weights``/``offset`` default to the shipped ones; ``terms`` keeps a
    subset of the cost terms (ablation). ``window``: ``"auto"`` (default) solves in windows
    and then whole from their answer within ``budget`` seconds, reporting the certified gap
    (:func:`solve_certified`; whole for solvers without a time limit); a number of frames
    solves in time windows only; ``None`` solves whole. ``overlap``: the windows' look-ahead
    in frames (default 150 for ``"auto"``, 300 for a number of frames). Parameters not given come from the
    solver's ``"assignment-windows"`` profile (:meth:`qvision.Solver.profile`: scip's
    linearised form closes this family's windows about twice as fast). ``split=True`` lets the
    assignment cut tracklets at their candidate switch points
    (:func:`~.splitting.split_costs`, each cut priced ``cut_cost``, default
    :data:`~.defaults.CUT_COST`): ``robot`` then names the pieces of ``pieces``. ``jersey_cuts``
    (default) first cuts every tracklet where its jersey turns to the other team
    (:func:`~.splitting.jersey_cuts`: two robots for certain), and solves the pieces as
    tracklets; where it cuts, ``robot`` names the pieces of ``pieces`` too, and ``costs``, if
    given, must be those of the cut game (:func:`~.splitting.cut_at_jersey_changes`). ``settings``:
    the cost terms' :class:`~.features.CostSettings` (default: the shipped ones), for the
    tracklets and their pieces alike; give either it or ``costs``."""
    import qvision

    from .metrics import MPIRScorer

    if weights is None:
        weights, offset = _shipped(terms, offset)
    params = {**qvision.get_solver(solver).profile("assignment-windows"), **params}
    if split and costs is not None:
        raise ValidationError("costs", "were given with split=True", "let identify compute the costs of the pieces "
                              "(pass settings=CostSettings(...) to change how)")
    if costs is not None and settings is not None:
        raise ValidationError("settings", "were given with costs", "give one: costs already fix their settings")
    original = game
    game, jersey = _cut_jerseys(game, costs) if jersey_cuts else (game, None)
    trajectories = field_trajectories(game, settings) if split else None  # once, for the tracklets and their pieces
    costs = costs or build_costs(game, settings, trajectories=trajectories)
    problem = TrackletAssignment.from_costs(costs, weights, offset, terms=terms, penalties=penalties)
    if window == "auto" and not qvision.get_solver(solver).time_limit_parameter:
        window = None  # nothing to bound the time or certify the answer with: whole
    if isinstance(window, str) and window != "auto":
        raise ValidationError("window", f"is {window!r}", 'give a number of frames, "auto" or None')
    began = time.perf_counter()
    uncut_budget = budget * (SPLIT_UNCUT_SHARE if split else 1.0)
    robot, status, windows, gap, size = _solve(problem, solver, window, overlap, uncut_budget, progress, params)
    pieces = None
    if split:
        # the cut program from the uncut answer, each piece on its tracklet's robot: an answer
        # of equal energy, so cutting never ends worse than not cutting (in eq. 5.1)
        pieces, cut_costs = split_costs(game, settings, trajectories=trajectories, whole=costs)
        problem = TrackletAssignment.from_costs(cut_costs, weights, offset, terms=terms, penalties=penalties,
                                                cut_cost=cut_cost)
        start = robot[pieces.parent]
        if window in (None, "auto"):
            left = None if window is None else budget - (time.perf_counter() - began)
            robot, record = solve_from(problem, start, solver, budget=left, **params)
            status, gap, size = str(record["status"]), record["gap"], (record["variables"], record["couplings"])
        else:
            robot, status, windows, _, size = _solve(problem, solver, window, overlap, None, None, params)
            robot = min((robot, start), key=problem.energy_of)  # the windows' answer unless the start is lower
    seconds = time.perf_counter() - began
    if size is None:
        program = problem.compile()  # for its size only (not timed); the windows compiled their own
        size = program.num_variables, int(program.couplings.nnz)
    if jersey is not None:  # the pieces name the tracklets of the game as given
        pieces = jersey if pieces is None else SplitGame(pieces.game, jersey.parent[pieces.parent])
    score = None
    if original.truth is not None:  # every piece keeps its boxes' rows: one scorer serves all
        solved = original if pieces is None else pieces.game
        score = (scorer or MPIRScorer(original)).score(robot[solved.tracklets.tracklet])
    return IdentifyOutput(robot, problem.energy_of(robot), seconds, *size, status, windows, score, gap, pieces,
                          0 if jersey is None else jersey.cuts)


def _solve(problem, solver, window, overlap, budget, progress, params):
    """``(robot, status, windows, gap, size)`` of ``problem`` solved in ``identify``'s mode
    (``size``: variables and couplings of the whole program, where it was compiled)."""
    import qvision

    if window == "auto":
        robot, record = solve_certified(problem, solver, budget=budget, progress=progress,
                                        overlap=AUTO_OVERLAP if overlap is None else overlap, **params)
        return robot, str(record["status"]), record["windows"], record["gap"], (record["variables"],
                                                                                record["couplings"])
    if window is None:
        solution = qvision.solve(problem, solver=solver, **params)
        status, gap = str(solution.result.info.get("status")), None
        if solution.feasible:
            gap = _certified_gap(status, solution.objective, solution.result.info.get("bound"))
        size = solution.program.num_variables, int(solution.program.couplings.nnz)
        return _robots_of(solution, problem.num_tracklets), status, [], gap, size
    robot, windows = solve_windowed(problem, solver, window=window, overlap=300 if overlap is None else overlap,
                                    progress=progress, **params)
    return robot, ", ".join(sorted({str(w["status"]) for w in windows})), windows, None, None
