"""``boltzmann``: sampled feasible solutions reweighted into a calibrated posterior (7.3.3)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from qvision.hookspecs import hookimpl
from qvision.posterior import boltzmann_posterior
from qvision.solver import PostProcessor


class BoltzmannPostProcessor(PostProcessor):
    """``p(Z|X) ∝ exp(−E(X|Z))`` over the distinct feasible solutions.

    ``E`` is the problem's data energy, not the penalised QUBO energy nor the sampler's
    temperature: for balanced k-means the Gaussian negative log-likelihood of eq. 7.11
    with standard deviation ``sigma``. With ``exhaustive`` the partition function is exact
    (a fresh enumeration at the matching temperature); otherwise it sums over the sampled
    feasible solutions.
    """

    name = "boltzmann"
    summary = "posterior over distinct feasible solutions, per-item marginals"

    def run(self, solution, solver, solver_params, *, sigma: float = 1.0, exact: bool = True):
        """Reweight.

        Parameters
        ----------
        sigma : float
            Standard deviation of the data model (for problems without one, the temperature).
        exact : bool
            Use the exact partition function when the solver was ``exhaustive``.
        """
        from qvision.errors import ValidationError

        if solution.problem is None:
            raise ValidationError("problem", "is a bare program", "boltzmann needs a declared problem")
        if not sigma > 0:
            raise ValidationError("sigma", f"is {sigma}", "use a positive standard deviation")
        log_partition = None
        if exact and solver == "exhaustive":
            temperature = solution.problem.boltzmann_temperature(sigma)
            info = solution.info
            if not np.isclose(info.get("temperature", np.nan), temperature):
                # The enumeration ran at another temperature: enumerate again at this one.
                from qvision.plugins.exhaustive import ExhaustiveSolver

                params = {k: v for k, v in solver_params.items() if k in ("max_states", "chunk_size")}
                info = ExhaustiveSolver().run(solution.program, solution.problem, num_samples=1,
                                              temperature=temperature, **params).info
            log_partition = info["log_partition_distinct"]
        posterior = boltzmann_posterior(solution.result, solution.problem, sigma=sigma,
                                        log_partition=log_partition)
        return replace(solution, extras={**solution.extras, "posterior": posterior})


@hookimpl
def register_postprocessors(register):
    register(BoltzmannPostProcessor)
