"""Cost weights by particle swarm optimisation (thesis 5.2.8), through nevergrad.

A particle is the weights of the cost terms and the offset. nevergrad searches the raw
box ``[0, 1]^L × [−1, 0)``; every candidate is mapped to non-negative weights summing to 1
(all-zero raw weights become equal weights) and its offset, and scored by the mean MPIR of
the training games, each solved by the chosen solver. Particles of one generation are
scored in parallel on the qvision executors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError

from .features import TERMS, CostSettings, build_costs
from .game import Game
from .metrics import MPIRScorer
from .splitting import cut_at_jersey_changes

__all__ = ["tune_weights", "TuningResult", "OPTIMISERS", "normalise"]

OPTIMISERS = ("pso", "de")
OFFSET_RANGE = (-1.0, -1e-3)
_STATE: dict = {}  # the training games of the running tuning, inherited by forked workers


@dataclass
class TuningResult:
    """Best weights found, their training MPIR, and the best-so-far curve per evaluation."""

    weights: dict[str, float]
    offset: float
    score: float
    evaluations: int
    history: list[float] = field(default_factory=list)
    optimiser: str = "pso"
    fitted_on: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"weights": self.weights, "offset": self.offset, "train_mpir": self.score,
                "evaluations": self.evaluations, "optimiser": self.optimiser, "fitted_on": self.fitted_on}


def normalise(raw, terms) -> dict[str, float]:
    """Raw non-negative values to weights summing to 1 (5.2.8)."""
    raw = np.clip(np.asarray(raw, dtype=np.float64), 0.0, None)
    total = raw.sum()
    raw = raw / total if total > 0 else np.full(len(raw), 1.0 / len(raw))
    return {t: float(v) for t, v in zip(terms, raw)}


def _score(item) -> float:
    """Mean MPIR over the training games of one candidate (runs in a worker)."""
    from .pipeline import identify

    s = _STATE
    return float(np.mean([identify(game, weights=item[1], offset=item[2], terms=s["terms"], penalties=s["penalties"],
                                   costs=costs, scorer=scorer, solver=s["solver"], window=s["window"],
                                   jersey_cuts=s["jersey_cuts"], **s["params"]).mpir
                          for game, costs, scorer in s["games"]]))


def tune_weights(games: list[Game], *, terms=TERMS, penalties: bool = True, optimiser: str = "pso",
                 particles: int = 50, iterations: int = 100, solver: str = "scip", window: int | None = None,
                 workers: int | None = None, seed: int = 0, progress: bool = True,
                 settings: CostSettings | None = None, jersey_cuts: bool = True, **params) -> TuningResult:
    """Weights and offset maximising mean MPIR over ``games`` (thesis 5.2.8: 50 particles,
    100 iterations, cognitive = social = 2).

    Parameters
    ----------
    games : list of Game
        Training games with ground truth.
    terms : sequence of str
        Cost terms kept (an ablation drops one); the others get no weight.
    penalties : bool
        Keep the penalty constraints (``False`` for their ablation).
    optimiser : ``"pso"`` or ``"de"``
        nevergrad's configurable PSO, or its differential evolution (the alternative).
    particles, iterations : int
        Swarm (or population) size and generations; ``particles × iterations`` evaluations.
    solver, window, **params
        How each candidate's games are solved.
    workers : int, optional
        Parallel evaluations (default: all cores; 0 in-process).
    settings : CostSettings, optional
        Scales and forms of the cost terms (default: the shipped ones).
    jersey_cuts : bool
        Cut tracklets where their jersey turns team, as ``identify`` does by default.
    """
    try:
        import nevergrad as ng
    except ImportError:
        raise MissingDependencyError("weight tuning", "nevergrad", extra="tune") from None
    from qvision.executors import executor
    from qvision.progress import progress_bar

    terms = tuple(terms)
    if not terms or set(terms) - set(TERMS):
        raise ValidationError("terms", f"is {terms!r}", f"choose from {', '.join(TERMS)}")
    if optimiser not in OPTIMISERS:
        raise ValidationError("optimiser", f"is {optimiser!r}", f"use one of {', '.join(OPTIMISERS)}")
    if particles < 2 or iterations < 1:
        raise ValidationError("particles/iterations", f"are {particles}/{iterations}",
                              "use at least 2 particles and 1 iteration")
    if not games:
        raise ValidationError("games", "are empty", "give training games with ground truth")
    _STATE.clear()
    solved = [cut_at_jersey_changes(g).game if jersey_cuts else g for g in games]  # what identify solves
    _STATE.update(games=[(g, build_costs(c, settings), MPIRScorer(g)) for g, c in zip(games, solved)], terms=terms,
                  penalties=penalties, solver=solver, window=window, params=params, jersey_cuts=jersey_cuts)
    parametrization = ng.p.Dict(raw=ng.p.Array(shape=(len(terms),), lower=0.0, upper=1.0),
                                offset=ng.p.Scalar(lower=OFFSET_RANGE[0], upper=OFFSET_RANGE[1]))
    parametrization.random_state = np.random.RandomState(seed)
    if optimiser == "pso":
        family = ng.families.ConfPSO(popsize=particles, phip=2.0, phig=2.0)
    else:
        family = ng.families.DifferentialEvolution(popsize=particles)
    search = family(parametrization=parametrization, budget=particles * iterations, num_workers=particles)
    best, best_candidate, history = -np.inf, None, []
    with executor(workers) as pool, progress_bar(total=particles * iterations, desc=f"{optimiser} evaluations",
                                         unit="eval", disable=not progress, leave=False) as bar:
        for _ in range(iterations):
            asked = [search.ask() for _ in range(particles)]
            items = [(k, normalise(c.value["raw"], terms), float(c.value["offset"])) for k, c in enumerate(asked)]
            for item, score in pool.map_unordered(_score, items):
                if isinstance(score, BaseException):
                    raise score
                search.tell(asked[item[0]], -score)
                if score > best:
                    best, best_candidate = score, item
                history.append(best)
                bar.update(1)
    _STATE.clear()
    return TuningResult(best_candidate[1], best_candidate[2], best, len(history), history, optimiser,
                        [g.name for g in games])
