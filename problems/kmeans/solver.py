"""``balanced-kmeans``: the classical baseline of thesis 7.4.1 as a solver."""

from __future__ import annotations

import numpy as np

from qvision.budget import BudgetError, ProblemSize, magnitude
from qvision.params import Int
from qvision.program import BinaryProgram
from qvision.result import Result
from qvision.solver import Solver

from .baseline import balanced_kmeans
from .model import BalancedKMeans


class BalancedKMeansSolver(Solver):
    """Lloyd iterations with a linear-sum-assignment step (Malinen & Fränti)."""

    name = "balanced-kmeans"
    consumes = "problem"
    problem_types = (BalancedKMeans,)
    summary = "classical balanced k-means baseline (assignment by linear sum assignment)"
    sample_count_parameter = "n_init"
    parameters = {
        "max_iter": Int(1000, low=1, doc="iteration limit of each run (1000 in the thesis)"),
        "n_init": Int(1, low=1, doc="independent k-means++ starts, each returned as a sample"),
        "seed": Int(None, low=0, doc="random seed"),
    }

    # One linear sum assignment of points to n slots is O(n³); past this it is hours.
    MAX_POINTS = 20000

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        if size.items is not None and size.items > cls.MAX_POINTS:
            raise BudgetError(
                f"balanced-kmeans: each iteration solves a {magnitude(size.items)} × "
                f"{magnitude(size.items)} assignment (O(n³)); past {magnitude(cls.MAX_POINTS)} "
                "points that is hours; cluster a sample of the points, or fewer at a time")

    def run(self, problem: BalancedKMeans, program: BinaryProgram, *, max_iter: int,
            n_init: int, seed: int | None) -> Result:
        rng = np.random.default_rng(seed)
        fits = [balanced_kmeans(problem.points, problem.sizes, max_iter=max_iter, seed=rng)
                for _ in range(n_init)]
        samples = np.stack([problem.encode(fit.labels) for fit in fits])
        info = {"status": "converged" if all(f.converged for f in fits) else "iteration_limit",
                "iterations": [f.iterations for f in fits]}
        return Result.from_samples(program, samples, info=info)
