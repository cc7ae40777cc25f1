"""``neal``: simulated annealing of the penalised BQM, through dwave-samplers."""

from __future__ import annotations

from qvision.hookspecs import hookimpl
from qvision.params import Float, Int, Seq
from qvision.solver import Solver


class NealSolver(Solver):
    """Simulated annealing (``dwave.samplers.SimulatedAnnealingSampler``).

    The deprecated ``dwave-neal`` package is an alias of the same sampler.
    """

    name = "neal"
    consumes = "bqm"
    summary = "simulated annealing of the penalised BQM (dwave-samplers)"
    required_modules = ("dwave.samplers",)
    parameters = {
        "num_reads": Int(100, low=1, doc="independent annealing runs"),
        "num_sweeps": Int(1000, low=1, doc="sweeps per run"),
        "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True,
                          doc="inverse temperatures at start and end (default: from the BQM)"),
        "seed": Int(None, low=0, high=2**32 - 1, doc="random seed"),
    }

    def run(self, bqm, *, num_reads: int, num_sweeps: int, beta_range: list[float] | None,
            seed: int | None):
        from dwave.samplers import SimulatedAnnealingSampler

        sampleset = SimulatedAnnealingSampler().sample(
            bqm, num_reads=num_reads, num_sweeps=num_sweeps,
            beta_range=None if beta_range is None else tuple(beta_range), seed=seed)
        sampleset.info["status"] = "sampled"
        sampleset.info["beta_range"] = list(sampleset.info.get("beta_range", beta_range or ()))
        return sampleset


@hookimpl
def register_solvers(register):
    register(NealSolver)
