"""``neal``: simulated annealing of the penalised BQM, through dwave-samplers."""

from __future__ import annotations

from qvision.hookspecs import hookimpl
from qvision.program import BinaryProgram
from qvision.result import Result
from qvision.solver import Solver


def multiplier_summary(program: BinaryProgram, multipliers) -> float | list[float]:
    """The multipliers as reported in ``info``: a scalar when they are all the same."""
    lam = program.multiplier_vector(multipliers)
    if len(lam) and (lam == lam[0]).all():
        return float(lam[0])
    return lam.tolist()


class NealSolver(Solver):
    """Simulated annealing (``dwave.samplers.SimulatedAnnealingSampler``).

    The deprecated ``dwave-neal`` package is an alias of the same sampler.
    """

    name = "neal"
    consumes = "bqm"
    summary = "simulated annealing of the penalised BQM (dwave-samplers)"
    required_modules = ("dwave.samplers",)

    def run(self, program: BinaryProgram, problem=None, *, num_reads: int = 100,
            num_sweeps: int = 1000, beta_range=None, seed: int | None = None,
            multipliers=None) -> Result:
        """Sample.

        Parameters
        ----------
        num_reads : int
            Independent annealing runs.
        num_sweeps : int
            Sweeps per run.
        beta_range : (float, float), optional
            Inverse temperatures at start and end; dwave-samplers picks them from the
            BQM's biases when omitted.
        seed : int, optional
        multipliers : optional
            Penalty multipliers; default :meth:`BinaryProgram.default_multiplier`.
        """
        from dwave.samplers import SimulatedAnnealingSampler

        bqm = program.to_bqm(multipliers)
        sampleset = SimulatedAnnealingSampler().sample(
            bqm, num_reads=num_reads, num_sweeps=num_sweeps,
            beta_range=None if beta_range is None else tuple(beta_range), seed=seed)
        info = {"status": "sampled", "multipliers": multiplier_summary(program, multipliers),
                "beta_range": list(sampleset.info.get("beta_range", beta_range or ()))}
        return Result.from_sampleset(sampleset, program, info=info)


@hookimpl
def register_solvers(register):
    register(NealSolver)
