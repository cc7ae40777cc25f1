"""``boltzmann``: sampled feasible solutions reweighted into a calibrated posterior (7.3.3)."""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any, Protocol

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.params import Bool, Choice, Float, Int
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import PostProcessor
from qvision.posterior import Posterior

special = lazy_module("scipy.special")


# A posterior is reported reliable when its reads were drawn no colder than this times its
# own inverse temperature, number at least MIN_READS, and leave at most MISSED_MASS_LIMIT
# of its mass unseen (see sample_reliability).
COLDER_LIMIT = 1.5
MIN_READS = 50
MISSED_MASS_LIMIT = 0.05
# Reads of the sampling-regime draw, where the solver asks for fewer, and sweeps each (a
# schedule that ends hot settles long before an optimiser's does: on balanced k-means
# 15/3/2, 200 sweeps gave the same posteriors as 1000, at a fifth of the time).
SAMPLING_READS = 2000
SAMPLING_SWEEPS = 200


class PosteriorProblem(Protocol):
    """What boltzmann reads from a problem. Each method is optional: a family defines the
    ones its structure needs, and the functions below stand in for the rest."""

    def canonical(self, samples: np.ndarray) -> np.ndarray:
        """Keys under which samples that are the same answer (a symmetry) coincide."""

    def posterior_temperature(self, sigma: float) -> float:
        """``T`` with data energy ``E(X|Z) = objective / T``."""

    def agreement_marginals(self, samples: np.ndarray, probabilities: np.ndarray) -> np.ndarray:
        """Per item, the posterior probability of agreeing with the first (MAP) sample."""


def canonical(problem, samples) -> np.ndarray:
    """The problem's ``canonical`` keys, or the samples themselves (no symmetry)."""
    hook = getattr(problem, "canonical", None)
    return hook(samples) if hook is not None else np.asarray(samples)


def posterior_temperature(problem, sigma: float) -> float:
    """The problem's ``posterior_temperature``, or ``sigma`` itself."""
    hook = getattr(problem, "posterior_temperature", None)
    return float(hook(sigma)) if hook is not None else float(sigma)


def agreement_marginals(problem, samples, probabilities) -> np.ndarray:
    """The problem's ``agreement_marginals``, or per variable the probability of taking the
    MAP sample's value."""
    hook = getattr(problem, "agreement_marginals", None)
    if hook is not None:
        return hook(samples, probabilities)
    samples = np.asarray(samples)
    return probabilities @ (samples == samples[0])


def sample_reliability(result: Result, problem, temperature: float) -> dict[str, Any]:
    """How far the feasible reads of ``result`` can be trusted to carry a posterior.

    Two ways a sample misleads the reweighting ``p ∝ exp(−objective/T)`` over the solutions
    it holds. A *collapsed* one was drawn colder than the posterior (an annealer's cold end,
    an optimiser's local minima): the tail the posterior weighs is missing however many
    reads there are, and every probability is overstated. ``drawn_beta`` is the cold end of
    the schedule the reads came from (``None`` for a solver without one, which is taken as
    an optimiser); it must not exceed ``1/T`` by more than :data:`COLDER_LIMIT`. A *thin*
    one has not met solutions with real posterior mass: ``missed_mass`` estimates it as the
    posterior mass of the solutions read exactly once (Good–Turing's rule weighted by the
    posterior: what was met once stands for what was not met). A sample drawn hotter than
    the posterior is harmless, the reweighting corrects it.
    """
    rows = np.flatnonzero(result.feasible)
    reads = int(result.num_occurrences[rows].sum())
    schedule = result.info.get("beta_range")
    drawn_beta = float(schedule[1]) if isinstance(schedule, (list, tuple)) and len(schedule) == 2 else None
    facts: dict[str, Any] = {"feasible_reads": reads, "drawn_beta": drawn_beta, "posterior_beta": 1.0 / temperature}
    if not reads:
        return {**facts, "missed_mass": 1.0, "reliable": False, "why": "no feasible read"}
    _, inverse = np.unique(canonical(problem, result.samples[rows]), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    counts = np.bincount(inverse, weights=result.num_occurrences[rows])
    objectives = np.zeros(len(counts))
    objectives[inverse] = result.objectives[rows]
    weights = np.exp(-(objectives - objectives.min()) / temperature)
    facts["missed_mass"] = float(weights[counts == 1].sum() / weights.sum())
    if drawn_beta is None:
        why = "the reads come from an optimiser, not from a temperature"
    elif drawn_beta > COLDER_LIMIT / temperature:
        why = f"the reads were drawn at β = {drawn_beta:.3g}, colder than the posterior's {1 / temperature:.3g}"
    elif reads < MIN_READS:
        why = f"{reads} feasible reads are too few"
    elif facts["missed_mass"] > MISSED_MASS_LIMIT:
        why = f"about {facts['missed_mass']:.0%} of its mass is unseen"
    else:
        why = ""
    return {**facts, "reliable": not why, "why": why}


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
    keys = canonical(problem, samples)
    _, first = np.unique(keys, axis=0, return_index=True)
    samples, objectives = samples[first], result.objectives[rows][first]
    energies = objectives / posterior_temperature(problem, sigma)
    order = np.argsort(energies, kind="stable")
    samples, objectives, energies = samples[order], objectives[order], energies[order]
    exact = log_partition is not None
    log_a = float(log_partition) if exact else float(special.logsumexp(-energies)) if len(energies) else 0.0
    probabilities = np.exp(-energies - log_a)
    marginals = agreement_marginals(problem, samples, probabilities) if len(samples) else np.zeros(0)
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
        "regime": Choice("sampling", ("sampling", "as-solved"),
                         doc="'sampling': draw the reads the posterior rests on at its own "
                         "temperature (solvers with a schedule); 'as-solved': reweight the solve's reads"),
        "resample": Bool(False, doc="also anneal to the posterior's temperature and add "
                                    "those samples (solvers with a temperature schedule)"),
        "resample_factor": Int(1, low=1, doc="that run takes this many times the solver's reads"),
    }

    @staticmethod
    def _with_samples_at(solution, resolve, temperature: float, factor: int) -> Result:
        """Samples of a schedule that stops at ``β = 1/temperature``, at the solve's own
        multipliers (to be added to the solution's result).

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
        extra.info["resampled_beta_range"] = [hot, cold]
        return extra

    @staticmethod
    def _sampling_draw(solution, resolve, temperature: float) -> Result:
        """Reads drawn where the posterior lives: penalties at the provable multipliers (every
        infeasible state above the feasible optimum, and no round that keeps the reads'
        spread small), a schedule that ends at ``β = 1/temperature`` (the reads then follow
        ``exp(−objective/T)`` on the feasible states, which is the posterior), and at least
        :data:`SAMPLING_READS` reads unless the caller set the count."""
        from qvision.plugins_api.annealing import logical_beta_range

        program = solution.program
        cold = 1.0 / temperature
        hot = min(logical_beta_range(program, program.to_bqm(program.provable_multipliers()))[0], cold)
        count, name = resolve.sample_count, resolve.solver.sample_count_parameter
        if count is not None and name not in resolve.params:  # a count the caller chose stays
            count = max(count, SAMPLING_READS)
        reads = {} if count is None else {name: count}
        declared = resolve.solver.declared_parameters()
        if "num_sweeps" in declared and "num_sweeps" not in resolve.params:  # enough to settle at T
            reads["num_sweeps"] = min(int(declared["num_sweeps"].default), SAMPLING_SWEEPS)
        drawn = resolve(multipliers="provable", beta_range=[hot, cold], **reads)
        drawn.info["sampling_beta_range"] = [hot, cold]
        return drawn

    def run(self, solution, resolve, *, sigma: float, exact: bool, regime: str, resample: bool,
            resample_factor: int):
        if solution.problem is None:
            raise ValidationError("problem", "is a bare program", "boltzmann needs a declared problem")
        problem = solution.problem
        temperature = posterior_temperature(problem, sigma)
        result = solution.result
        partition = solution.result.partition
        log_partition = None
        if exact and partition is not None:
            log_partition = partition.log_partition(temperature, distinct=True)
        drawn = result  # the reads the posterior's reliability is judged on
        drawn_regime = "as-solved"
        if log_partition is None and regime == "sampling" and resolve.temperature_schedule:
            drawn = self._sampling_draw(solution, resolve, temperature)
            lam = result.info.get("multipliers")  # joined rows carry energies at one multiplier
            energies = drawn.objectives if lam is None else solution.program.energy(drawn.samples, lam)
            result = result.extended(dataclasses.replace(drawn, energies=energies),
                                     info={**result.info, "sampling_beta_range": drawn.info["sampling_beta_range"]})
            drawn_regime = "sampling"
        if resample:
            extra = self._with_samples_at(solution, resolve, temperature, resample_factor)
            result = result.extended(extra, info={**result.info, "resampled_beta_range":
                                                  extra.info["resampled_beta_range"]})
        posterior = boltzmann_posterior(result, problem, sigma=sigma, log_partition=log_partition)
        if log_partition is not None:
            posterior.info.update(regime="exact", missed_mass=0.0, reliable=True)
        else:
            posterior.info.update(regime=drawn_regime, **sample_reliability(drawn, problem, temperature))
            if not posterior.info["reliable"]:
                warnings.warn(
                    f"boltzmann: the posterior is unreliable ({posterior.info['distinct_solutions']} "
                    f"distinct solutions from {posterior.info['feasible_reads']} feasible reads; "
                    f"{posterior.info['why']}), so its probabilities are overstated; raise the reads, "
                    "use an annealer with regime='sampling', or an exact solver", stacklevel=2)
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
        facts = {k: posterior.info[k] for k in ("regime", "reliable", "why", "missed_mass",
                                                 "feasible_reads", "drawn_beta") if k in posterior.info}
        return {"map_probability": posterior.map_probability, "exact": posterior.exact,
                "log_partition": posterior.log_partition,
                "distinct_solutions": int(len(posterior.samples)), **facts,
                "alternatives": [{"answer": problem.answer_to_dict(answer), "probability": p}
                                 for answer, p in list(posterior.alternatives(problem))[:10]]}


@hookimpl
def register_postprocessors(register):
    register(BoltzmannPostProcessor)
