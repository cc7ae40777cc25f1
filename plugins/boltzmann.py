"""``boltzmann``: sampled feasible solutions reweighted into a calibrated posterior (7.3.3)."""

from __future__ import annotations

from typing import Any

import numpy as np

from qvision.errors import ValidationError
from qvision.hookspecs import hookimpl
from qvision.lazy import lazy_module
from qvision.params import Bool, Float, Int
from qvision.posterior import Posterior
from qvision.result import Result
from qvision.solver import PostProcessor

special = lazy_module("scipy.special")


def boltzmann_posterior(result: Result, problem, *, sigma: float = 1.0,
                        log_partition: float | None = None) -> Posterior:
    """Reweight the distinct feasible samples of ``result`` by ``exp(−E(X|Z))``.

    ``E`` is the problem's data energy: ``objective / problem.posterior_temperature(sigma)``
    (for balanced k-means the Gaussian negative log-likelihood of eq. 7.11). Solutions that
    ``problem.canonical`` maps to the same key (a relabelling of clusters) are one solution.
    ``log_partition`` (from an exact enumeration at the same temperature) replaces the sum
    over the sampled solutions.
    """
    rows = np.flatnonzero(result.feasible)
    samples = result.samples[rows]
    keys = problem.canonical(samples)
    _, first = np.unique(keys, axis=0, return_index=True)
    samples, objectives = samples[first], result.objectives[rows][first]
    energies = objectives / problem.posterior_temperature(sigma)
    order = np.argsort(energies, kind="stable")
    samples, objectives, energies = samples[order], objectives[order], energies[order]
    exact = log_partition is not None
    log_a = float(log_partition) if exact else float(special.logsumexp(-energies)) if len(energies) else 0.0
    probabilities = np.exp(-energies - log_a)
    marginals = problem.agreement_marginals(samples, probabilities) if len(samples) else np.zeros(0)
    return Posterior(samples, objectives, energies, probabilities, log_a, exact, marginals,
                     {"sigma": sigma, "distinct_solutions": int(len(samples))})


class BoltzmannPostProcessor(PostProcessor):
    """``p(Z|X) ∝ exp(−E(X|Z))`` over the distinct feasible solutions.

    ``E`` is the problem's data energy, not the penalised QUBO energy nor the sampler's
    temperature: for balanced k-means the Gaussian negative log-likelihood of eq. 7.11
    with standard deviation ``sigma``. When the solver's Result carries an exact partition
    function (a declared capability, e.g. of ``exhaustive``), the normaliser is exact;
    otherwise it sums over the sampled feasible solutions.
    """

    name = "boltzmann"
    summary = "posterior over distinct feasible solutions, per-item marginals"
    parameters = {
        "sigma": Float(1.0, low=0, low_open=True,
                       doc="standard deviation of the data model (else the temperature)"),
        "exact": Bool(True, doc="use the exact partition function when the result has one"),
        "resample": Bool(False, doc="also anneal to the posterior's temperature and add "
                                    "those samples (solvers with a temperature schedule)"),
        "resample_factor": Int(1, low=1, doc="that run takes this many times the solver's reads"),
    }

    @staticmethod
    def _with_samples_at(solution, resolve, temperature: float, factor: int) -> Result:
        """The solution's result with samples of a schedule that stops at ``β = 1/temperature``
        added.

        An annealer's own schedule ends cold: right for the optimum, but its reads then
        collapse onto a few minima and the posterior misses the alternatives it weighs. A
        second run with the same multipliers that stops where the posterior lives supplies
        them; the posterior only needs which distinct solutions exist, not how often.
        """
        if not resolve.temperature_schedule:
            raise ValidationError("resample", f"is set but solver {resolve.name!r} has no "
                                  "temperature schedule", "use an annealer (neal, sqa) or "
                                  "resample=False")
        result = solution.result
        cold = 1.0 / temperature
        hot = min(float((result.info.get("beta_range") or [cold])[0]), cold)
        reads = {} if resolve.sample_count is None else {
            resolve.solver.sample_count_parameter: resolve.sample_count * factor}
        extra = resolve(multipliers=result.info.get("multipliers"), beta_range=[hot, cold], **reads)
        info = {**result.info, "resampled_beta_range": [hot, cold]}
        return result.extended(extra, info=info)

    def run(self, solution, resolve, *, sigma: float, exact: bool, resample: bool,
            resample_factor: int):
        if solution.problem is None:
            raise ValidationError("problem", "is a bare program", "boltzmann needs a declared problem")
        temperature = solution.problem.posterior_temperature(sigma)
        result = solution.result
        if resample:
            result = self._with_samples_at(solution, resolve, temperature, resample_factor)
        partition = solution.result.partition
        log_partition = None
        if exact and partition is not None:
            log_partition = partition.log_partition(temperature, distinct=True)
        posterior = boltzmann_posterior(result, solution.problem, sigma=sigma,
                                        log_partition=log_partition)
        return solution.with_extra(self.name, posterior, result=result)

    @classmethod
    def accessors(cls):
        return {
            "posterior": lambda solution, posterior: posterior,
            "probability": lambda solution, posterior: (
                None if solution.best is None else posterior.map_probability),
            "alternatives": lambda solution, posterior: (
                lambda: posterior.alternatives(solution.problem)),
        }

    @classmethod
    def report(cls, posterior: Posterior, solution) -> dict[str, Any]:
        problem = solution.problem
        return {"map_probability": posterior.map_probability, "exact": posterior.exact,
                "log_partition": posterior.log_partition,
                "distinct_solutions": int(len(posterior.samples)),
                "alternatives": [{"answer": problem.answer_to_dict(answer), "probability": p}
                                 for answer, p in list(posterior.alternatives(problem))[:10]]}


@hookimpl
def register_postprocessors(register):
    register(BoltzmannPostProcessor)
