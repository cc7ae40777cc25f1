"""``maxset``: MaxsetSearch (thesis Algorithm 1) over a posterior."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qvision.errors import QvisionError
from qvision.params import Float, Int
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.solver import PostProcessor
from qvision.posterior import Posterior


@dataclass
class Maxset:
    """A subset of items whose joint answer holds with probability ``probability``."""

    items: np.ndarray          # indices of the retained points (or variables)
    answer: np.ndarray         # their labels (or values) in the MAP solution's labelling
    probability: float
    steps: int
    reached: bool              # whether p_min was reached before the solutions ran out
    history: list[dict[str, Any]] = field(default_factory=list)
    rounds: int = 0            # times the solver was asked for more samples
    reliable: bool = True      # whether the posterior it rests on is (Posterior.reliable)

    def to_dict(self) -> dict[str, Any]:
        return {"items": self.items.tolist(), "answer": self.answer.tolist(),
                "points": int(len(self.items)), "probability": self.probability,
                "steps": self.steps, "reached": self.reached, "rounds": self.rounds,
                "reliable": self.reliable}


def item_answer(problem, sample) -> np.ndarray:
    """The MAP answer as per-item values (``-1`` marks a removed item): the problem's
    ``item_answer`` where it defines one, else the sample's variables."""
    hook = getattr(problem, "item_answer", None)
    return hook(sample) if hook is not None else np.asarray(sample, dtype=np.int64).copy()


def intersect_answers(problem, current, sample) -> np.ndarray:
    """``current`` without the items on which ``sample`` disagrees: the problem's
    ``intersect_answers`` where it defines one (after aligning labels), else item by item."""
    hook = getattr(problem, "intersect_answers", None)
    if hook is not None:
        return hook(current, sample)
    out = current.copy()
    out[(out >= 0) & (np.asarray(sample) != out)] = -1
    return out


def maxset_search(posterior: Posterior, problem, p_min: float = 0.9) -> Maxset:
    """Algorithm 1: intersect aligned solutions, most probable first, until ``p > p_min``."""
    current = item_answer(problem, posterior.samples[0])
    p = float(posterior.probabilities[0])
    history = [{"probability": p, "items": int(np.sum(current >= 0))}]
    i = 1
    while p <= p_min and i < len(posterior.samples):
        current = intersect_answers(problem, current, posterior.samples[i])
        p += float(posterior.probabilities[i])
        history.append({"probability": p, "items": int(np.sum(current >= 0))})
        i += 1
    items = np.flatnonzero(current >= 0)
    return Maxset(items, current[items], min(p, 1.0), i, p > p_min, history)


class MaxsetPostProcessor(PostProcessor):
    """The points whose joint assignment holds with probability at least ``p_min``."""

    name = "maxset"
    summary = "maximum pointset reaching a posterior probability (after a posterior, e.g. boltzmann)"
    parameters = {
        "p_min": Float(0.9, low=0, high=1, high_open=True,
                       doc="accumulate aligned solutions until their posterior mass exceeds this"),
        "max_rounds": Int(4, low=0, doc="times to ask the solver for 8x more samples when the "
                                        "solutions run out before p_min"),
        "budget_seconds": Float(60.0, low=0, low_open=True,
                                doc="ask for no round of more samples that would end later than this "
                                "(a round of 8x the samples is taken to last 8x the one before)"),
    }

    def run(self, solution, resolve, *, p_min: float, max_rounds: int, budget_seconds: float):
        import time

        rounds, start = 0, time.perf_counter()
        last = float(solution.info.get("wall_time") or 0.0)  # the solve this one starts from
        while True:
            posterior = solution.extra_of_type(Posterior)
            if posterior is None:
                raise QvisionError("maxset needs a posterior: use post=['boltzmann', 'maxset']")
            if not len(posterior.samples):
                raise QvisionError("maxset: no feasible solution to start from")
            found = maxset_search(posterior, solution.problem, p_min)
            if found.reached or rounds == max_rounds:
                break
            if time.perf_counter() - start + 8 * last > budget_seconds:
                break  # the next round would end past the budget
            before = time.perf_counter()
            larger = resolve.more_samples(8)  # the solutions ran out: ask for more
            if larger is None:
                break
            solution, rounds, last = larger, rounds + 1, time.perf_counter() - before
        found.rounds = rounds
        if found.reached and not posterior.reliable:  # its probabilities are overstated
            found.reached, found.reliable = False, False
            warnings.warn(f"maxset: the posterior is unreliable (see boltzmann's warning), so "
                          f"probability {found.probability:.3f} does not show p_min={p_min} is reached; "
                          "raise the reads or use an exact solver", stacklevel=2)
        elif not found.reached:
            warnings.warn(f"maxset reached probability {found.probability:.3f}, not p_min={p_min}, "
                          f"after {rounds} rounds of more samples: the {len(posterior.samples)} "
                          f"solutions ran out; raise {resolve.solver.sample_count_parameter or 'the samples'}"
                          ", max_rounds or budget_seconds", stacklevel=2)
        return solution.with_extra(self.name, found)


@hookimpl
def register_postprocessors(register):
    register(MaxsetPostProcessor)
