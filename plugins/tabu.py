"""``tabu``: tabu search of the penalised BQM — dwave-samplers' ``TabuSampler`` through the
generic dimod adapter (:func:`qvision.ocean.samplers.dimod_solver`), with qvision's rules for
the parameters a run's length depends on and a guard against hopeless runs."""

from __future__ import annotations

from qvision.ocean.dimod_adapter import dimod_solver
from qvision.params import Float, Int
from qvision.plugins_api.budget import (
    BudgetError,
    ProblemSize,
    check_bqm_memory,
    duration,
)
from qvision.plugins_api.hookspecs import hookimpl

# The parameters tabu's length depends on get qvision rules (checked before any work);
# the rest of TabuSampler's parameters pass through as the sampler takes them.
RULES = {
    "num_reads": Int(10, low=1, doc="independent searches"),
    "timeout": Int(20, low=1, doc="milliseconds each search may run"),
    "seed": Int(None, low=0, high=2**32 - 1, doc="random seed"),
}
BUDGET = Float(1800.0, low=0, low_open=True, doc="refuse a run that would take longer than this")


class TabuSolver(dimod_solver("dwave.samplers:TabuSampler", name="tabu", parameters=RULES,
                              summary="tabu search of the penalised BQM (dwave-samplers TabuSampler)")):
    """Multistart tabu search (Palubeckis' MST2) on the penalised BQM: each read searches
    for ``timeout`` milliseconds from a random start."""

    @classmethod
    def declared_parameters(cls):
        return {**super().declared_parameters(), "budget_seconds": BUDGET}

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        check_bqm_memory(cls.name, size)
        seconds = params["num_reads"] * params["timeout"] / 1000
        if seconds > params["budget_seconds"]:
            raise BudgetError(f"tabu: {params['num_reads']} reads of {params['timeout']} ms take "
                              f"{duration(seconds)}, more than budget_seconds="
                              f"{params['budget_seconds']:g}; lower num_reads or timeout")

    def run(self, bqm, **params):
        params.pop("budget_seconds", None)
        tenure = params.get("tenure")
        if isinstance(tenure, int) and not isinstance(tenure, bool):  # the sampler's own bound
            params["tenure"] = min(tenure, max(bqm.num_variables - 1, 0))
        return super().run(bqm, **params)


@hookimpl
def register_solvers(register):
    register(TabuSolver)
