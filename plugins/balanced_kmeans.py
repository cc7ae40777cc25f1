"""``balanced-kmeans``: the classical baseline of thesis 7.4.1 as a solver."""

from __future__ import annotations

from qvision.hookspecs import hookimpl
from qvision.problems.kmeans import BalancedKMeans, balanced_kmeans
from qvision.program import BinaryProgram
from qvision.result import Result
from qvision.solver import Solver


class BalancedKMeansSolver(Solver):
    """Lloyd iterations with a linear-sum-assignment step (Malinen & Fränti)."""

    name = "balanced-kmeans"
    consumes = "problem"
    problem_types = (BalancedKMeans,)
    summary = "classical balanced k-means baseline (assignment by linear sum assignment)"

    def run(self, program: BinaryProgram, problem: BalancedKMeans = None, *,
            max_iter: int = 1000, n_init: int = 1, seed: int | None = None) -> Result:
        """Cluster.

        Parameters
        ----------
        max_iter : int
            Iteration limit of each run (1000 in the thesis).
        n_init : int
            Independent k-means++ starts; every run is returned as one sample.
        seed : int, optional
        """
        import numpy as np

        rng = np.random.default_rng(seed)
        fits = [balanced_kmeans(problem.points, problem.sizes, max_iter=max_iter, seed=rng)
                for _ in range(n_init)]
        samples = np.stack([problem.encode(fit.labels) for fit in fits])
        info = {"status": "converged" if all(f.converged for f in fits) else "iteration_limit",
                "iterations": [f.iterations for f in fits]}
        return Result.from_samples(program, samples, info=info)


@hookimpl
def register_solvers(register):
    register(BalancedKMeansSolver)
