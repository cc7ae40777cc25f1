"""``neal``: simulated annealing of the penalised BQM, through dwave-samplers."""

from __future__ import annotations

from qvision.params import Float
from qvision.plugins_api.annealing import ANNEALING_PARAMETERS, AnnealingSolver
from qvision.plugins_api.hookspecs import hookimpl

# Where on the log-β scale between the hot and the cold end an anneal from a warm start begins:
# hot enough to leave a local optimum, too cold to forget the start. (measured:
# docs/guide/defaults.md)
WARM_START_COOLING = 0.8
# Share of the reads that start from a warm start. (measured: docs/guide/defaults.md)
WARM_SHARE = 0.5


class NealSolver(AnnealingSolver):
    """Simulated annealing (``dwave.samplers.SimulatedAnnealingSampler``).

    The deprecated ``dwave-neal`` package is an alias of the same sampler.
    """

    name = "neal"
    summary = "simulated annealing of the penalised BQM (dwave-samplers)"
    required_modules = ("dwave.samplers",)
    takes_initial_states = True
    warm_start_cooling = WARM_START_COOLING
    parameters = {**ANNEALING_PARAMETERS,
                  "warm_share": Float(WARM_SHARE, low=0, high=1,
                                      doc="share of reads started from a warm start, where the "
                                      "problem gives one (the rest start at random)")}

    def run(self, bqm, *, num_reads: int, num_sweeps: int, beta_range: list[float] | None,
            seed: int | None, budget_seconds: float, warm_share: float, initial_state=None,
            start_beta_range: list[float] | None = None):
        return self.anneal(bqm, num_reads=num_reads, num_sweeps=num_sweeps, beta_range=beta_range,
                           seed=seed, initial_state=initial_state, start_beta_range=start_beta_range,
                           warm_share=warm_share)

    def sampler(self):
        from dwave.samplers import SimulatedAnnealingSampler

        return SimulatedAnnealingSampler()


@hookimpl
def register_solvers(register):
    register(NealSolver)
