"""qvision and Ocean both ways: solvers as :class:`dimod.Sampler`\\ s, samplers as solvers.

:func:`sampler` gives any qvision solver that consumes a BQM or a program as a real
:class:`dimod.Sampler` (``parameters``, ``properties``, ``sample(bqm) -> SampleSet``), so
Ocean composites wrap it::

    dimod.SpinReversalTransformComposite(qvision.sampler("scip")).sample(bqm)

:func:`~qvision.ocean.dimod_adapter.dimod_solver` goes the other way (its own module, which
loads no dimod until a sampler runs, since solver plugins are built with it at import).

>>> import dimod
>>> bqm = dimod.BinaryQuadraticModel({"a": 1.5, "b": -1.0}, {("a", "b"): -3.0}, 0.0, "SPIN")
>>> best = sampler("exhaustive").sample(bqm).first
>>> {v: int(s) for v, s in best.sample.items()}, float(best.energy)
({'a': -1, 'b': -1}, -3.5)
"""

from __future__ import annotations

from typing import Any

import dimod
import numpy as np

from qvision.errors import UnsupportedProblemError, ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.registry import get_solver
from qvision.plugins_api.solver import Solver
from qvision.program.binary_program import columns_of
from qvision.program.formats import from_bqm
from qvision.solving.run import SolverCall, bqm_answer, run_solver

__all__ = ["sampler", "SolverSampler"]


def sampler(solver: str | type[Solver], **defaults: Any) -> "SolverSampler":
    """The qvision solver ``solver`` as a :class:`dimod.Sampler`.

    Parameters
    ----------
    solver : str or Solver class
        A solver that consumes a ``bqm`` or a ``program``; one that consumes a ``problem``
        (a family baseline) is refused: a BQM is not its input.
    **defaults
        Parameters every ``sample`` call gets unless it passes its own.

    Examples
    --------
    >>> import dimod
    >>> bqm = dimod.BinaryQuadraticModel({"x": -1.0, "y": 1.0}, {("x", "y"): 2.0}, 0.0, "BINARY")
    >>> best = dimod.TrackingComposite(sampler("exhaustive")).sample(bqm).first
    >>> {v: int(s) for v, s in best.sample.items()}, float(best.energy)
    ({'x': 1, 'y': 0}, -1.0)
    """
    return SolverSampler(solver, **defaults)


class SolverSampler(dimod.Sampler):
    """A qvision solver as a :class:`dimod.Sampler` (see :func:`sampler`).

    ``sample(bqm, **parameters)`` takes the solver's declared parameters (``qvision
    solvers --parameters``) and, for annealers that start from a warm start, dimod's
    ``initial_states``; it returns a :class:`dimod.SampleSet` over the BQM's own labels and
    vartype, with the solver's ``info`` (status, timings).

    Parameters
    ----------
    solver : str or Solver class
        See :func:`sampler`.
    **defaults
        Parameters every ``sample`` call gets unless it passes its own.

    Examples
    --------
    >>> import dimod
    >>> neal = SolverSampler("neal", num_reads=20, seed=1)
    >>> "num_reads" in neal.parameters, neal.properties["consumes"]
    (True, 'bqm')
    >>> bqm = dimod.BinaryQuadraticModel({"x": -1.0}, {}, 0.0, "SPIN")
    >>> int(neal.sample(bqm).first.sample["x"])
    1
    """

    def __init__(self, solver: str | type[Solver], **defaults: Any):
        cls = get_solver(solver) if isinstance(solver, str) else solver
        if not (isinstance(cls, type) and issubclass(cls, Solver)):
            raise ValidationError("solver", f"is {solver!r}", "give a solver name from qvision.solvers()")
        if cls.consumes == "problem":
            raise UnsupportedProblemError(
                f"solver {cls.name!r} consumes a family's problem, not a BQM; qvision.sampler "
                "takes solvers that consume 'bqm' or 'program' (see `qvision solvers`)")
        cls.resolve_parameters({k: v for k, v in defaults.items() if k not in _DIMOD_KEYS})
        self.solver = cls
        self.defaults = dict(defaults)

    @property
    def parameters(self) -> dict[str, list]:
        names = [k for k in self.solver.declared_parameters() if k != "multipliers"]
        if self.solver.takes_initial_states:
            names += list(_DIMOD_KEYS)
        return {name: [] for name in names}

    @property
    def temperature_schedule(self) -> bool:
        """Whether the solver's ``beta_range`` is an annealing schedule (its declaration)."""
        return bool(self.solver.temperature_schedule)

    @property
    def warm_start_cooling(self) -> float | None:
        """Where the solver's reads from a warm start begin (its declaration)."""
        return self.solver.warm_start_cooling

    @property
    def properties(self) -> dict[str, Any]:
        return {"qvision_solver": self.solver.name, "consumes": self.solver.consumes,
                "summary": self.solver.summary}

    def sample(self, bqm, **parameters) -> "dimod.SampleSet":
        """Sample ``bqm`` (BINARY or SPIN, any labels) with the solver's parameters."""
        params = {**self.defaults, **parameters}
        if not bqm.num_variables:  # one state, the empty one; no solver need be asked
            self.solver.resolve_parameters({k: v for k, v in params.items() if k not in _DIMOD_KEYS})
            return dimod.SampleSet.from_samples_bqm((np.zeros((1, 0), dtype=np.int8), []), bqm,
                                                    info={"status": "optimal"})
        states = params.pop("initial_states", None)
        start_range = params.pop("start_beta_range", None)
        binary = bqm if bqm.vartype is dimod.BINARY else bqm.change_vartype(dimod.BINARY, inplace=False)
        if self.solver.consumes == "bqm":  # straight to the solver: no program to build
            warm = None if states is None else _first_state(states, list(binary.variables), bqm.vartype)
            sampleset = self.run_bqm(binary, params, warm, start_range)
        else:
            program = from_bqm(binary)
            if states is not None:
                program.warm_start = _first_state(states, program.variables, bqm.vartype)
            result = run_solver(program, None, SolverCall.checked(self.solver, params))
            info = {k: v for k, v in result.info.items() if k != "parameters"}
            sampleset = dimod.SampleSet.from_samples_bqm((result.samples.astype(np.int8), program.variables),
                                                         binary, num_occurrences=result.num_occurrences, info=info)
        return sampleset if bqm.vartype is dimod.BINARY else sampleset.change_vartype(dimod.SPIN, inplace=False)

    def run_bqm(self, bqm, params: dict[str, Any], warm_start=None, start_range=None) -> "dimod.SampleSet":
        """A ``bqm`` solver's own run on a BINARY ``bqm``, its parameters and size checked first."""
        call = SolverCall.checked(self.solver, params)
        call.solver.check_size(ProblemSize(bqm.num_variables, bqm.num_interactions), call.resolved)
        run = call.run_parameters()
        if call.solver.takes_initial_states and warm_start is not None:
            run["initial_state"] = warm_start
            if start_range is not None:
                run["start_beta_range"] = start_range
        return bqm_answer(call.solver, call.solver().run(bqm, **run))


# dimod's names for a warm start, which SolverSampler turns into the solver's own.
_DIMOD_KEYS = ("initial_states", "start_beta_range")


def _first_state(states, variables: list, vartype) -> np.ndarray:
    """The first of dimod ``initial_states`` (samples-like) as a 0/1 vector over ``variables``."""
    array, labels = dimod.as_samples(states)
    if not len(array):
        raise ValidationError("initial_states", "is empty", "give at least one state")
    row = array[0, columns_of(variables, labels, "initial_states")].astype(float)
    return (row + 1) / 2 if vartype is dimod.SPIN else row
