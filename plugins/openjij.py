"""``openjij``: OpenJij's simulated annealing or simulated quantum annealing of the BQM.

OpenJij seeds a whole call with one seed, so every read of a seeded call repeats one
trajectory (20 seeded reads of a 90-variable k-means BQM: 1 distinct sample). With a seed,
this plugin therefore runs one read per call, each with its own seed drawn from the given
one; without a seed it makes a single call of ``num_reads`` reads.
"""

from __future__ import annotations

import numpy as np

from qvision.interrupt import deferred_interrupt, read_progress
from qvision.params import Choice, Float, Int, Seq
from qvision.plugins_api.annealing import ANNEALING_PARAMETERS
from qvision.plugins_api.budget import ProblemSize, check_annealing_size
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.solver import Solver

MAX_TROTTER = 10_000
DEFAULT_TROTTER = 4  # OpenJij's own default number of slices


class OpenJijSolver(Solver):
    """OpenJij's ``SASampler`` (``method="sa"``) or ``SQASampler`` (``method="sqa"``)."""

    name = "openjij"
    consumes = "bqm"
    summary = "OpenJij simulated annealing or simulated quantum annealing of the penalised BQM"
    required_modules = ("openjij",)
    extra = "openjij"
    sample_count_parameter = "num_reads"
    # Not declared a temperature schedule: for SQA, beta_range's end is a fixed β, so the
    # solve pipeline's schedule and boltzmann's resample would mean something else there.
    parameters = {
        "method": Choice("sa", ("sa", "sqa"), doc="classical (sa) or path-integral (sqa) annealing"),
        **ANNEALING_PARAMETERS,
        "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True,
                          doc="sa: inverse temperatures at start and end (default: OpenJij's "
                              "from the BQM); sqa: the end value is its fixed β"),
        "trotter": Int(None, low=2, high=MAX_TROTTER,
                       doc="sqa: Trotter slices (OpenJij's default when None); each multiplies the work"),
        "seed": Int(None, low=0, high=2**31 - 1, doc="random seed (then one call per read)"),
    }

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        # SQA anneals every Trotter slice: the work and the memory grow with their number.
        slices = (params.get("trotter") or DEFAULT_TROTTER) if params.get("method") == "sqa" else 1
        check_annealing_size(cls.name, size, params["num_reads"], params["num_sweeps"] * slices,
                             params["budget_seconds"])

    def run(self, bqm, *, method: str, num_reads: int, num_sweeps: int,
            beta_range: list[float] | None, trotter: int | None, seed: int | None,
            budget_seconds: float):
        import dimod
        import openjij

        if method == "sa":
            sampler = openjij.SASampler()
            options = {} if beta_range is None else {"beta_min": beta_range[0],
                                                     "beta_max": beta_range[1]}
        else:
            sampler = openjij.SQASampler()
            options = {} if beta_range is None else {"beta": beta_range[1]}
            if trotter is not None:
                options["trotter"] = trotter
        if seed is None:
            calls = [(num_reads, None)]
        else:
            seeds = np.random.SeedSequence(seed).generate_state(num_reads) % (2**31 - 1)
            calls = [(1, int(s)) for s in seeds]
        parts = []
        # cimod types its labels by the first one: labels of mixed types (a tuple of an int
        # and a string, say) fail in its constructor, so OpenJij sees integers only (dimod
        # leaves integer labels as they are and maps only the others)
        numbered, label_of = bqm.relabel_variables_as_integers(inplace=False)
        with deferred_interrupt() as interrupted, read_progress(num_reads, self.name) as tick:
            for reads, call_seed in calls:
                response = sampler.sample(numbered, num_reads=reads, num_sweeps=num_sweeps,
                                          seed=call_seed, **options)
                parts.append(dimod.SampleSet.from_samples_bqm(
                    (response.record.sample, [label_of.get(v, v) for v in response.variables]), bqm))
                for _ in range(reads):
                    tick()
                if interrupted():
                    break  # leaving the block raises KeyboardInterrupt
        sampleset = dimod.concatenate(parts)
        sampleset.info.update(status="sampled", method=method)
        return sampleset


@hookimpl
def register_solvers(register):
    register(OpenJijSolver)
