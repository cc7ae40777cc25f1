"""``sqa``: simulated quantum annealing (path-integral Monte Carlo) of the penalised BQM.

dwave-samplers' ``PathIntegralAnnealingSampler`` anneals a transverse-field Ising model by
path-integral Monte Carlo: the closest offline stand-in for a quantum annealer.
"""

from __future__ import annotations

from qvision.budget import ProblemSize, check_annealing_size
from qvision.hookspecs import hookimpl
from qvision.interrupt import deferred_interrupt, read_progress
from qvision.params import Float, Int, Seq
from qvision.solver import Solver


class SQASolver(Solver):
    """Path-integral (simulated quantum) annealing, one read per run."""

    name = "sqa"
    consumes = "bqm"
    summary = "simulated quantum annealing of the penalised BQM (dwave-samplers path integral)"
    required_modules = ("dwave.samplers",)
    sample_count_parameter = "num_reads"
    parameters = {
        "num_reads": Int(100, low=1, doc="independent annealing runs"),
        "num_sweeps": Int(1000, low=1, doc="sweeps per run"),
        "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True,
                          doc="inverse temperatures at start and end (default: from the BQM)"),
        "seed": Int(None, low=0, high=2**32 - 1, doc="random seed"),
        "budget_seconds": Float(1800.0, low=0, low_open=True,
                                doc="refuse a run estimated to take longer than this"),
    }

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        check_annealing_size(cls.name, size, params["num_reads"], params["num_sweeps"],
                             params["budget_seconds"])

    def run(self, bqm, *, num_reads: int, num_sweeps: int, beta_range: list[float] | None,
            seed: int | None, budget_seconds: float):
        from dwave.samplers import PathIntegralAnnealingSampler

        with deferred_interrupt() as interrupted, read_progress(num_reads, self.name) as tick:
            sampleset = PathIntegralAnnealingSampler().sample(
                bqm, num_reads=num_reads, num_sweeps=num_sweeps,
                beta_range=None if beta_range is None else tuple(beta_range), seed=seed,
                interrupt_function=lambda: tick() or interrupted())
        # Keep the facts a table can hold; the sampler's own schedule arrays stay behind.
        facts = {"status": "sampled",
                 "beta_range": list(sampleset.info.get("beta_range", beta_range or ()))}
        sampleset.info.clear()
        sampleset.info.update(facts)
        return sampleset


@hookimpl
def register_solvers(register):
    register(SQASolver)
