"""``neal``: simulated annealing of the penalised BQM, through dwave-samplers."""

from __future__ import annotations

from qvision.annealing import AnnealingSolver
from qvision.hookspecs import hookimpl


class NealSolver(AnnealingSolver):
    """Simulated annealing (``dwave.samplers.SimulatedAnnealingSampler``).

    The deprecated ``dwave-neal`` package is an alias of the same sampler.
    """

    name = "neal"
    summary = "simulated annealing of the penalised BQM (dwave-samplers)"
    required_modules = ("dwave.samplers",)
    takes_initial_states = True

    def sampler(self):
        from dwave.samplers import SimulatedAnnealingSampler

        return SimulatedAnnealingSampler()


@hookimpl
def register_solvers(register):
    register(NealSolver)
