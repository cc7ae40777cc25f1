"""``balanced-kmeans``: the classical baseline of thesis 7.4.1 as a solver."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from qvision.interrupt import read_progress
from qvision.params import Int
from qvision.plugins_api.budget import BudgetError, ProblemSize, magnitude
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver
from qvision.program import BinaryProgram

if TYPE_CHECKING:
    from .model import BalancedKMeans



class BalancedKMeansSolver(Solver):
    """Lloyd iterations with a linear-sum-assignment step (Malinen & Fränti)."""

    name = "balanced-kmeans"
    consumes = "problem"
    problem_types = ("balanced-kmeans",)  # by kind: listing solvers loads no scipy
    summary = "classical balanced k-means baseline (assignment by linear sum assignment)"
    sample_count_parameter = "n_init"
    parameters = {
        "max_iter": Int(1000, low=1, doc="iteration limit of each run (1000 in the thesis)"),
        "n_init": Int(1, low=1, doc="independent k-means++ starts, each returned as a sample"),
        "seed": Int(None, low=0, doc="random seed"),
    }

    # One linear sum assignment of points to n slots is O(n³): here 0.7-0.8 s an iteration at 4000
    # points (uniform 2-D and clustered 3-D data), 3.5 s at 6000, so about 8 s at 8000. (measured:
    # docs/guide/defaults.md)
    MAX_POINTS = 8000

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        if size.items is not None and size.items > cls.MAX_POINTS:
            raise BudgetError(
                f"balanced-kmeans: each iteration solves a {magnitude(size.items)} × "
                f"{magnitude(size.items)} assignment (O(n³)); past {magnitude(cls.MAX_POINTS)} "
                "points a run takes an hour or more; cluster a sample of the points, or fewer at a time")

    def run(self, problem: BalancedKMeans, program: BinaryProgram, *, max_iter: int,
            n_init: int, seed: int | None) -> Result:
        from .baseline import balanced_kmeans

        rng = np.random.default_rng(seed)
        # Iterations are seconds each on thousands of points: show that the run is alive.
        with read_progress(max_iter * n_init, "balanced-kmeans iterations") as tick:
            fits = [balanced_kmeans(problem.points, problem.sizes, max_iter=max_iter, seed=rng, tick=tick)
                    for _ in range(n_init)]
        samples = np.stack([problem.encode(fit.labels) for fit in fits])
        info = {"status": "converged" if all(f.converged for f in fits) else "iteration_limit",
                "iterations": [f.iterations for f in fits]}
        return Result.from_samples(program, samples, info=info)
