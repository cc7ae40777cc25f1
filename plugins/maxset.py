"""``maxset``: MaxsetSearch (thesis Algorithm 1) over the Boltzmann posterior."""

from __future__ import annotations

from dataclasses import replace

from qvision.hookspecs import hookimpl
from qvision.posterior import maxset_search
from qvision.solver import PostProcessor


class MaxsetPostProcessor(PostProcessor):
    """The points whose joint assignment holds with probability at least ``p_min``."""

    name = "maxset"
    summary = "maximum pointset reaching a posterior probability (needs boltzmann first)"

    def run(self, solution, solver, solver_params, *, p_min: float = 0.9):
        """Search.

        Parameters
        ----------
        p_min : float
            Accumulate aligned solutions until their posterior mass exceeds this.
        """
        from qvision.errors import QvisionError, ValidationError

        if not 0 <= p_min < 1:
            raise ValidationError("p_min", f"is {p_min}", "use a probability in [0, 1)")
        if solution.posterior is None:
            raise QvisionError("maxset needs a posterior: use post=['boltzmann', 'maxset']")
        if not len(solution.posterior.samples):
            raise QvisionError("maxset: no feasible solution to start from")
        found = maxset_search(solution.posterior, solution.problem, p_min)
        return replace(solution, extras={**solution.extras, "maxset": found})


@hookimpl
def register_postprocessors(register):
    register(MaxsetPostProcessor)
