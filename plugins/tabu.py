"""``tabu``: tabu search of the penalised BQM (dwave-samplers ``TabuSampler``)."""

from __future__ import annotations

from qvision.budget import BudgetError, ProblemSize, check_bqm_memory, duration
from qvision.hookspecs import hookimpl
from qvision.params import Float, Int
from qvision.solver import Solver


class TabuSolver(Solver):
    """Multistart tabu search (Palubeckis' MST2) on the penalised BQM: each read searches
    for ``timeout`` milliseconds from a random start."""

    name = "tabu"
    consumes = "bqm"
    summary = "tabu search of the penalised BQM (dwave-samplers TabuSampler)"
    required_modules = ("dwave.samplers",)
    sample_count_parameter = "num_reads"
    parameters = {
        "num_reads": Int(10, low=1, doc="independent searches"),
        "timeout": Int(20, low=1, doc="milliseconds each search may run"),
        "tenure": Int(None, low=1, doc="tabu tenure (default: a quarter of the variables, at most 20)"),
        "seed": Int(None, low=0, high=2**32 - 1, doc="random seed"),
        "budget_seconds": Float(1800.0, low=0, low_open=True,
                                doc="refuse a run that would take longer than this"),
    }

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        check_bqm_memory(cls.name, size)
        seconds = params["num_reads"] * params["timeout"] / 1000
        if seconds > params["budget_seconds"]:
            raise BudgetError(f"tabu: {params['num_reads']} reads of {params['timeout']} ms take "
                              f"{duration(seconds)}, more than budget_seconds="
                              f"{params['budget_seconds']:g}; lower num_reads or timeout")

    def run(self, bqm, *, num_reads: int, timeout: int, tenure: int | None, seed: int | None,
            budget_seconds: float):
        from dwave.samplers import TabuSampler

        if tenure is not None:
            tenure = min(tenure, max(bqm.num_variables - 1, 0))  # the sampler's own bound
        sampleset = TabuSampler().sample(bqm, num_reads=num_reads, timeout=timeout,
                                         tenure=tenure, seed=seed)
        sampleset.info["status"] = "sampled"
        return sampleset


@hookimpl
def register_solvers(register):
    register(TabuSolver)
