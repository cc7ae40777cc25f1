"""What annealing samplers share: one parameter block, one size guard, one sampling loop
that answers Ctrl-C and shows its reads."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from qvision.interrupt import deferred_interrupt, read_progress
from qvision.lazy import lazy_module
from qvision.params import Float, Int, Seq
from qvision.plugins_api.budget import (
    ProblemSize,
    annealing_seconds,
    check_annealing_size,
)
from qvision.plugins_api.solver import Solver

dimod = lazy_module("dimod")

__all__ = ["AnnealingSolver", "ANNEALING_PARAMETERS", "logical_beta_range", "warm_start_beta_range",
           "schedule_parameters", "WARM_START_ARGUMENTS"]

# Keywords of AnnealingSolver.run that carry a warm start: the solve pipeline passes them to a
# solver that declares takes_initial_states, never to one that does not.
WARM_START_ARGUMENTS = frozenset({"initial_state", "start_beta_range"})

# The parameter block of every annealer (dimod's annealing interface).
ANNEALING_PARAMETERS = {
    "num_reads": Int(100, low=1, doc="independent annealing runs"),
    "num_sweeps": Int(1000, low=1, doc="sweeps per run"),
    "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True, increasing=True,
                      doc="inverse temperatures at start and end (default: from the BQM)"),
    "seed": Int(None, low=0, high=2**32 - 1, doc="random seed"),
    "budget_seconds": Float(1800.0, low=0, low_open=True,
                            doc="refuse a run estimated to take longer than this"),
}


def logical_beta_range(program, bqm, quantile: float = 0.1) -> list[float]:
    """An annealing schedule's ``[hot, cold]`` from the BQM and its logical problem.

    The hot end is dwave-samplers' (the BQM's largest field is accepted half the time, so
    penalty barriers can be crossed). Its cold end makes the BQM's smallest field a 1 %
    move; when a few couplings are near zero (weak similarities of a tracking window) that
    is absurdly cold — β = 35,723 on a 20-frame window, where the objective's moves settle
    by β ≈ 8 — and most sweeps are spent frozen. The cold end is therefore capped where the
    objective's own ``quantile`` coupling or bias is accepted 1 % of the time. On balanced
    k-means the cap lies above dwave-samplers' end and changes nothing; on TUD-Campus
    windows it raises neal's IDF1 from 0.467 to 0.6 at the same sweeps. A program that
    states its ``energy_resolution`` gets the cold end where that difference is a 1 % move.
    """
    from dwave.samplers.sa.sampler import default_beta_range

    hot, cold = (float(b) for b in default_beta_range(bqm))
    if program.energy_resolution is not None:  # the problem says what must be resolved
        return [hot, max(hot, math.log(100) / program.energy_resolution)]
    scale = np.abs(np.concatenate([program.couplings.data, program.linear]))
    scale = scale[scale > 1e-12]
    if len(scale):
        cold = min(cold, math.log(100) / float(np.quantile(scale, quantile)))
    return [hot, max(hot, cold)]


def warm_start_beta_range(hot: float, cold: float, cooling: float) -> list[float]:
    """``[β_hot^(1−c) β_cold^c, β_cold]``: the cold part of a schedule, for reads that
    start from a warm start rather than from random states (``c``: the solver's
    ``warm_start_cooling``).

    >>> warm_start_beta_range(0.01, 100.0, 0.5)
    [1.0, 100.0]
    """
    return [hot ** (1 - cooling) * cold ** cooling, cold]


def schedule_parameters(program, bqm, params: dict[str, Any], *, schedule: bool,
                        warm_cooling: float | None, initial_states: bool) -> dict[str, Any]:
    """What a sampler of ``program``'s ``bqm`` is given beside the caller's ``params``: the
    program's schedule (``beta_range``, where the sampler takes one as an annealing
    ``schedule`` and the caller left it out; ``start_beta_range`` for reads from the warm
    start, with ``warm_cooling``) and its warm start as dimod ``initial_states``."""
    added: dict[str, Any] = {}
    if schedule and params.get("beta_range") is None:
        added["beta_range"] = logical_beta_range(program, bqm)  # not the BQM's alone
        if program.warm_start is not None and warm_cooling is not None:
            # reads from the start refine it, not melt it
            added["start_beta_range"] = warm_start_beta_range(*added["beta_range"], warm_cooling)
    if program.warm_start is not None and initial_states and "initial_states" not in params:
        added["initial_states"] = (program.warm_start.astype(np.int8)[None], program.variables)
    return added


# Seconds a batch of reads may take: Ctrl-C is answered between batches. The sampler's own
# interrupt_function would answer it between reads, but makes it anneal one read per call
# (6-9 % slower than one call for all reads on 200-1000 variables, benchmarks/adapter.py).
BATCH_SECONDS = 0.5


def _batches(sample, reads: int, seed: int | None, interrupted, estimate: float):
    r"""Samplesets of ``reads`` reads in all, from ``sample(k, seed=...)`` calls of ``k``
    reads each, in batches of about :data:`BATCH_SECONDS` by the run's ``estimate``\ d
    seconds (:func:`~qvision.plugins_api.budget.annealing_seconds`, taken 8 times over, as it can be that
    low on small sparse models); stops early when ``interrupted()``. The sizes depend on the
    estimate alone, never on a clock, so a seed gives the same reads on every machine; a run
    estimated far below a batch is one call. Batch ``b > 0`` is seeded by ``seed`` and ``b``."""
    per_read = 8 * estimate / max(reads, 1)
    size = reads if 10 * estimate <= BATCH_SECONDS else max(1, int(BATCH_SECONDS / max(per_read, 1e-12)))
    done, number = 0, 0
    while done < reads and not (done and interrupted()):
        batch_seed = seed if seed is None or number == 0 else int(
            np.random.SeedSequence([seed, number]).generate_state(1)[0] % 2**31)
        count = min(size, reads - done)
        yield sample(count, seed=batch_seed)
        done, number = done + count, number + 1


class AnnealingSolver(Solver):
    """Base class of samplers with dimod's annealing interface (``num_reads``,
    ``num_sweeps``, ``beta_range``, ``seed``, ``interrupt_function``).

    A subclass sets ``name``, ``summary``, ``required_modules`` and implements
    :meth:`sampler`, the dimod sampler to run.
    """

    consumes = "bqm"
    sample_count_parameter = "num_reads"
    temperature_schedule = True
    supplied_arguments = WARM_START_ARGUMENTS
    parameters = ANNEALING_PARAMETERS
    # Facts of the sampler's own info kept in the Result (schedules and arrays are not).
    kept_info: ClassVar[tuple[str, ...]] = ("beta_range",)

    def sampler(self):
        """The dimod sampler that anneals."""
        raise NotImplementedError

    @classmethod
    def check_size(cls, size: ProblemSize, params: dict[str, Any]) -> None:
        check_annealing_size(cls.name, size, params["num_reads"], params["num_sweeps"],
                             params["budget_seconds"])

    def run(self, bqm, *, num_reads: int, num_sweeps: int, beta_range: list[float] | None,
            seed: int | None, budget_seconds: float, initial_state=None,
            start_beta_range: list[float] | None = None):
        """Sample ``bqm``; with ``initial_state`` every read starts there (see :meth:`anneal`)."""
        return self.anneal(bqm, num_reads=num_reads, num_sweeps=num_sweeps, beta_range=beta_range,
                           seed=seed, initial_state=initial_state, start_beta_range=start_beta_range)

    def anneal(self, bqm, *, num_reads: int, num_sweeps: int, beta_range: list[float] | None,
               seed: int | None, initial_state=None, start_beta_range: list[float] | None = None,
               warm_share: float = 1.0):
        """Sample ``bqm``. With ``initial_state``, ``warm_share`` of the reads (at least
        one) start there, on ``start_beta_range`` if given (the cold part of the schedule),
        and the rest start from random states on ``beta_range`` (seed + 1)."""
        runs = [(num_reads, beta_range, seed, {})]
        if initial_state is not None:
            warm = max(1, int(round(num_reads * warm_share)))
            start = {"initial_states": (np.asarray(initial_state, dtype=np.int8)[None], list(bqm.variables)),
                     "initial_states_generator": "tile"}
            runs = [(warm, start_beta_range or beta_range, seed, start)]
            if warm < num_reads:
                runs.append((num_reads - warm, beta_range, None if seed is None else seed + 1, {}))
        samplesets = []
        sampler = self.sampler()
        # Ctrl-C ends after the current batch of reads; a terminal sees the reads go by.
        with deferred_interrupt() as interrupted, read_progress(num_reads, self.name) as tick:
            for reads, schedule, run_seed, states in runs:
                if samplesets and interrupted():
                    break
                for batch in _batches(lambda k, seed: sampler.sample(
                        bqm, num_reads=k, num_sweeps=num_sweeps,
                        beta_range=None if schedule is None else tuple(schedule), seed=seed, **states),
                        reads, run_seed, interrupted,
                        annealing_seconds(bqm.num_variables, bqm.num_interactions, reads, num_sweeps)):
                    samplesets.append(batch)
                    tick(len(batch))
        sampleset = samplesets[0] if len(samplesets) == 1 else dimod.concatenate(samplesets)
        facts = {key: samplesets[-1].info[key] for key in self.kept_info if key in samplesets[-1].info}
        if "beta_range" in facts:
            facts["beta_range"] = list(facts["beta_range"])
        sampleset.info.clear()
        sampleset.info.update(status="sampled", **facts)
        return sampleset
