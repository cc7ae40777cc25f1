"""Default penalty multipliers for samplers: a cheap estimate, raised until it holds.

The provable bound (:meth:`BinaryProgram.provable_multipliers`) guarantees that the feasible
optimum is the ground state, but it is about ten times what samplers need, and the barrier
between feasible states grows with it (about 2λ), so simulated annealing at that bound
lands far from the optimum. The default ``"auto"`` starts instead from the first-order
multipliers of the problem's feasible point (no single flip away from it pays, eq. 6.14),
times ``GROWTH``, and raises them by that factor while the lowest-energy sample is
infeasible — faster where needed so that the last of ``MAX_ROUNDS`` rounds is the provable
bound itself, so a problem whose estimate is far too small still ends with a feasible
answer. The answer is the round holding the best feasible sample; every round is in the
history. A problem that proves multipliers row by row (``row_multipliers``, for example
the exclusion encoding of frame assignment, whose moves pass through feasible states) gets
them at once, in one round.

Measured on balanced k-means with 3 clusters of 30, 45 and 60 points, 3 seeds each, neal
at its defaults: within 1 % of the best known objective on 9 of 9 instances (mean 1.1 s),
where the provable bound gave 28–90 % above.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import MULTIPLIERS, Solver
from qvision.program.binary_program import BinaryProgram
from qvision.program.slack import with_slack_variables

__all__ = ["GROWTH", "MAX_ROUNDS", "escalate", "multiplier_summary", "sample_penalised",
           "requested_multipliers", "program_solver_parameters"]

# The one name under which solvers declare the multipliers (Solver.declared_parameters).
KEY = "multipliers"

GROWTH = 1.5
MAX_ROUNDS = 6


def escalate(program: BinaryProgram, sample: Callable[[np.ndarray], Result]
             ) -> tuple[Result, list[dict[str, Any]]]:
    """Sample at rising multipliers (see the module docstring); return the best round's
    Result and the history. Without a feasible point, or with the problem's own per-row
    proof, the provable multipliers are used once."""
    point = program.feasible_point
    if program.has_row_multipliers or point is None or not len(program.penalty_rows):
        lam = program.multiplier_vector(None)
        source = "row proof" if program.has_row_multipliers else "provable"
        return sample(lam), [{"round": 1, "source": source, "max": float(lam.max(initial=0))}]
    lam = program.first_order_multipliers(point) * GROWTH
    bound = None  # the provable bound, computed only if the estimate does not hold
    best, history = None, []
    for round_ in range(1, MAX_ROUNDS + 1):
        result = sample(lam)
        lowest = int(np.argmin(result.energies)) if result.num_samples else None
        holds = lowest is not None and bool(result.feasible[lowest])
        index = result.best_index
        objective = None if index is None else float(result.objectives[index])
        history.append({"round": round_, "max": float(lam.max(initial=0)),
                        "mean": float(lam.mean()), "feasible_fraction": result.feasible_fraction,
                        "lowest_energy_feasible": holds, "best_objective": objective})
        if best is None or (objective is not None and objective < best[0]):
            best = (np.inf if objective is None else objective, result)
            result.info["multiplier_round"] = round_
        if holds or round_ == MAX_ROUNDS:
            break
        # Rise by GROWTH, or faster where that is needed to reach the provable bound by the
        # last round, which is the bound itself: the escalation never ends below it.
        remaining = MAX_ROUNDS - round_
        bound = program.provable_multipliers() if bound is None else bound
        if remaining == 1:
            lam = bound
        else:
            top = max(float(lam.max(initial=0)), 1e-12)
            lam = lam * max(GROWTH, (float(bound.max(initial=0)) / top) ** (1.0 / remaining))
    return best[1], history


def multiplier_summary(lam: np.ndarray) -> float | list[float]:
    """The multipliers as reported in ``info``: a scalar when they are all the same."""
    if len(lam) and (lam == lam[0]).all():
        return float(lam[0])
    return lam.tolist()


def requested_multipliers(resolved: Mapping[str, Any]):
    """The multipliers a call asks for (``"auto"`` where it names none)."""
    return resolved.get(KEY)


def program_solver_parameters(cls: type[Solver], run: dict[str, Any], program: BinaryProgram
                              ) -> tuple[dict[str, Any], dict[str, Any]]:
    """A ``program`` solver's run parameters, with ``"auto"`` or ``"provable"`` multipliers
    as ``None`` (exact search ranks infeasible states by the bound), and what the result's
    ``info`` records of the multipliers used."""
    if isinstance(run.get(KEY), str):
        run = {**run, KEY: None}
    if cls.supports_multipliers and run.get(KEY) is not None:
        return run, {KEY: multiplier_summary(program.multiplier_vector(run[KEY]))}
    return run, {}


def sample_penalised(program: BinaryProgram, multipliers,
                     sample: Callable[[BinaryProgram, Any], Result]) -> Result:
    """``program`` sampled through its penalised BQM: ``sample(program, bqm)`` answers one
    BQM; ``multipliers`` ``None`` or ``"auto"`` escalate (:func:`escalate`), ``"provable"``
    or values are one round. Inequality rows are held as equalities over slack bits
    (:mod:`qvision.program.slack`), which the answer leaves out again."""
    if len(program.ineq_names):
        slacked = sample_penalised(with_slack_variables(program), multipliers, sample)
        n = program.num_variables  # the slack bits come after the program's variables
        return Result.from_samples(program, slacked.samples[:, :n], energies=slacked.energies,
                                   num_occurrences=slacked.num_occurrences,
                                   info={**slacked.info, "slack_variables": slacked.samples.shape[1] - n})

    def at(lam: np.ndarray) -> Result:
        bqm = program.to_bqm(lam)
        if not bqm.num_variables:  # one state, the empty one (some samplers return none)
            info = {"status": "optimal"} if program.is_feasible(np.zeros((1, 0)))[0] else {}
            result = Result.from_samples(program, np.zeros((1, 0)), info=info)
        else:
            result = sample(program, bqm)
        result.info[KEY] = multiplier_summary(lam)
        return result

    if MULTIPLIERS.is_default(multipliers):
        result, history = escalate(program, at)
        result.info.update(multiplier_rounds=len(history), multiplier_history=history)
        return result
    return at(program.multiplier_vector(None if isinstance(multipliers, str) else multipliers))
