"""``neal``: simulated annealing of the penalised BQM, through dwave-samplers."""

from __future__ import annotations

from qvision.annealing import ANNEALING_PARAMETERS, WARM_SHARE, AnnealingSolver
from qvision.hookspecs import hookimpl
from qvision.params import Float


class NealSolver(AnnealingSolver):
    """Simulated annealing (``dwave.samplers.SimulatedAnnealingSampler``).

    The deprecated ``dwave-neal`` package is an alias of the same sampler.
    """

    name = "neal"
    summary = "simulated annealing of the penalised BQM (dwave-samplers)"
    required_modules = ("dwave.samplers",)
    takes_initial_states = True
    parameters = {**ANNEALING_PARAMETERS,
                  "warm_share": Float(WARM_SHARE, low=0, high=1,
                                      doc="share of reads started from a warm start, where the "
                                      "problem gives one (the rest start at random)")}

    def sampler(self):
        from dwave.samplers import SimulatedAnnealingSampler

        return SimulatedAnnealingSampler()


@hookimpl
def register_solvers(register):
    register(NealSolver)
