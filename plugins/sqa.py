"""``sqa``: simulated quantum annealing (path-integral Monte Carlo) of the penalised BQM.

dwave-samplers' ``PathIntegralAnnealingSampler`` anneals a transverse-field Ising model by
path-integral Monte Carlo: the closest offline stand-in for a quantum annealer.
"""

from __future__ import annotations

from qvision.plugins_api.annealing import AnnealingSolver
from qvision.plugins_api.hookspecs import hookimpl


class SQASolver(AnnealingSolver):
    """Path-integral (simulated quantum) annealing, one read per run."""

    name = "sqa"
    summary = "simulated quantum annealing of the penalised BQM (dwave-samplers path integral)"
    required_modules = ("dwave.samplers",)

    def sampler(self):
        from dwave.samplers import PathIntegralAnnealingSampler

        return PathIntegralAnnealingSampler()


@hookimpl
def register_solvers(register):
    register(SQASolver)
