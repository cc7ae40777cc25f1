"""Ocean samplers registered through the generic dimod adapter, with no wrapper of their
own: ``steepest-descent`` (dwave-samplers ``SteepestDescentSolver``, a greedy descent from
random or given states). Any other :class:`dimod.Sampler` registers the same way::

    register(qvision.dimod_solver("my_package:MySampler", name="mine"))
"""

from __future__ import annotations

from qvision.ocean.dimod_adapter import dimod_solver
from qvision.plugins_api.hookspecs import hookimpl

SteepestDescent = dimod_solver("dwave.samplers:SteepestDescentSolver", name="steepest-descent",
                               summary="greedy steepest descent of the penalised BQM (dwave-samplers)")


@hookimpl
def register_solvers(register):
    register(SteepestDescent)
