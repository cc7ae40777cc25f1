"""Penalties as a composite: a constrained program sampled through any dimod sampler.

:class:`PenaltyComposite` wraps a child :class:`dimod.Sampler` as dwave-system's
``EmbeddingComposite`` wraps a QPU: it turns what the child cannot take (here a
:class:`~qvision.BinaryProgram` or a CQM with constraints) into what it can (a BQM with
penalty multipliers), samples, and reads the answer back. It owns what the dispatcher used
to do inside: the multipliers (``"auto"``: estimated and raised in rounds while the
lowest-energy sample is infeasible, with their history; ``"provable"``; or values, per row),
the annealing schedule read off the program (for children that take ``beta_range``), and
the program's warm start (for children that take ``initial_states``), and inequality rows,
held as equalities over slack bits (:mod:`qvision.slack`). ``qvision.solve``
runs every BQM solver through it; a user puts it around any sampler:

>>> import dimod
>>> from dwave.samplers import SimulatedAnnealingSampler
>>> cqm = dimod.ConstrainedQuadraticModel()
>>> x = list(dimod.Binaries(["a", "b", "c"]))
>>> cqm.set_objective(-1 * x[0] - 2 * x[1] - 3 * x[2])
>>> _ = cqm.add_constraint(x[0] + x[1] + x[2] == 1, label="one")
>>> best = PenaltyComposite(SimulatedAnnealingSampler()).sample_cqm(cqm, num_reads=20, seed=1).first
>>> {v: int(s) for v, s in best.sample.items()}, float(best.energy)
({'a': 0, 'b': 0, 'c': 1}, -3.0)
"""

from __future__ import annotations

from typing import Any

import dimod
import numpy as np

from .annealing import logical_beta_range, warm_start_beta_range
from .interchange import from_bqm, from_cqm
from .multipliers import escalate, multiplier_summary
from .params import Multipliers
from .program import BinaryProgram
from .result import Result
from .slack import with_slack_variables
from .solver import MULTIPLIERS

__all__ = ["PenaltyComposite"]


class PenaltyComposite(dimod.ComposedSampler):
    """Sample constrained binary programs through a child that samples BQMs.

    Parameters
    ----------
    child : dimod.Sampler
        Any sampler of BQMs (an Ocean sampler, a composite, ``qvision.sampler(name)``).

    Notes
    -----
    ``sample_program(program, multipliers="auto", **parameters)`` returns a
    :class:`~qvision.Result` (objective, feasibility, multiplier rounds in ``info``);
    ``sample_cqm(cqm, ...)`` and ``sample(bqm, ...)`` return a :class:`dimod.SampleSet`
    over the model's own variables, with ``is_feasible`` and ``objective`` vectors.

    Examples
    --------
    >>> import qvision
    >>> program = qvision.BinaryProgram(["a", "b", "c"], linear=[1.0, -2.0, 0.5],
    ...                                 eq_matrix=[[1, 1, 1]], eq_rhs=[1])
    >>> result = PenaltyComposite(dimod.ExactSolver()).sample_program(program, multipliers="provable")
    >>> best = result.objectives[result.feasible].argmin()
    >>> result.samples[result.feasible][best].tolist()
    [0, 1, 0]
    """

    def __init__(self, child: dimod.Sampler):
        self._children = [child]

    @property
    def children(self) -> list:
        return self._children

    @property
    def parameters(self) -> dict[str, list]:
        return {**self.child.parameters, "multipliers": []}

    @property
    def properties(self) -> dict[str, Any]:
        return {"child_properties": self.child.properties}

    def sample_program(self, program: BinaryProgram, *, multipliers: Multipliers | str = None,
                       **parameters: Any) -> Result:
        """Sample ``program`` with penalty ``multipliers`` (``None`` or ``"auto"``:
        escalated; ``"provable"``; a scalar, one value per penalty row, or a mapping)."""
        if len(program.ineq_names):  # a BQM holds them as equalities over slack bits
            slacked = self.sample_program(with_slack_variables(program), multipliers=multipliers, **parameters)
            n = program.num_variables  # the slack bits come after the program's variables
            return Result.from_samples(program, slacked.samples[:, :n], energies=slacked.energies,
                                       num_occurrences=slacked.num_occurrences,
                                       info={**slacked.info, "slack_variables": slacked.samples.shape[1] - n})
        if MULTIPLIERS.is_default(multipliers):
            result, history = escalate(program, lambda lam: self._sample_at(program, lam, parameters))
            result.info.update(multiplier_rounds=len(history), multiplier_history=history)
            return result
        lam = program.multiplier_vector(None if isinstance(multipliers, str) else multipliers)
        return self._sample_at(program, lam, parameters)

    def _sample_at(self, program: BinaryProgram, lam: np.ndarray, parameters: dict) -> Result:
        bqm = program.to_bqm(lam)
        if not bqm.num_variables:  # one state, the empty one (some samplers return none)
            info = {"status": "optimal"} if program.is_feasible(np.zeros((1, 0)))[0] else {}
            result = Result.from_samples(program, np.zeros((1, 0)), info=info)
        else:
            result = Result.from_sampleset(self.child.sample(bqm, **self._schedule(program, bqm, parameters)),
                                           program)
        result.info["multipliers"] = multiplier_summary(lam)
        return result

    def _schedule(self, program: BinaryProgram, bqm, parameters: dict) -> dict[str, Any]:
        """The caller's parameters, with the program's schedule and warm start where the
        child takes them and the caller left them out."""
        takes = self.child.parameters
        # A qvision solver says whether beta_range is an annealing schedule (openjij's SQA
        # reads its end as a fixed β); any other child: whether it takes one at all.
        schedule = getattr(self.child, "temperature_schedule", "beta_range" in takes)
        params = dict(parameters)
        if schedule and params.get("beta_range") is None:
            params["beta_range"] = logical_beta_range(program, bqm)  # not the BQM's alone
            cooling = getattr(self.child, "warm_start_cooling", None)
            if program.warm_start is not None and "start_beta_range" in takes and cooling is not None:
                # reads from the start refine it, not melt it
                params["start_beta_range"] = warm_start_beta_range(*params["beta_range"], cooling)
        if program.warm_start is not None and "initial_states" in takes and "initial_states" not in params:
            params["initial_states"] = (program.warm_start.astype(np.int8)[None], program.variables)
        return params

    def sample_cqm(self, cqm: dimod.ConstrainedQuadraticModel, *, multipliers=None,
                   **parameters: Any) -> dimod.SampleSet:
        """Sample a CQM of binary variables (see :func:`~qvision.interchange.from_cqm`)."""
        result = self.sample_program(from_cqm(cqm), multipliers=multipliers, **parameters)
        return dimod.SampleSet.from_samples(  # a CQM's energy is its objective (dimod's rule)
            (result.samples, result.variables), dimod.BINARY, energy=result.objectives,
            num_occurrences=result.num_occurrences, info=dict(result.info), objective=result.objectives,
            is_feasible=result.feasible, sort_labels=False)

    def sample(self, bqm: dimod.BinaryQuadraticModel, **parameters: Any) -> dimod.SampleSet:
        """Sample an unconstrained BQM: no penalty to add, so the child's answer comes back
        with the program's schedule and warm start applied."""
        parameters.pop("multipliers", None)
        binary = bqm if bqm.vartype is dimod.BINARY else bqm.change_vartype(dimod.BINARY, inplace=False)
        result = self._sample_at(from_bqm(binary), np.zeros(0), parameters)
        sampleset = dimod.SampleSet.from_samples_bqm((result.samples.astype(np.int8), result.variables), binary,
                                                     num_occurrences=result.num_occurrences, info=dict(result.info))
        return sampleset if bqm.vartype is dimod.BINARY else sampleset.change_vartype(dimod.SPIN, inplace=False)
