"""Penalties as a composite: a constrained program sampled through any dimod sampler.

:class:`PenaltyComposite` wraps a child :class:`dimod.Sampler` as dwave-system's
``EmbeddingComposite`` wraps a QPU: it turns what the child cannot take (here a
:class:`~qvision.BinaryProgram` or a CQM with constraints) into what it can (a BQM with
penalty multipliers), samples, and reads the answer back. It is the solve pipeline's own
penalty rounds (:func:`~qvision.solving.multipliers.sample_penalised`: multipliers
escalated, provable or given; inequality rows as equalities over slack bits) around a dimod
child, which gets the program's annealing schedule where it takes ``beta_range`` and its
warm start where it takes ``initial_states``. A user puts it around any sampler:

>>> import dimod
>>> from dwave.samplers import SimulatedAnnealingSampler
>>> cqm = dimod.ConstrainedQuadraticModel()
>>> x = list(dimod.Binaries(["a", "b", "c"]))
>>> cqm.set_objective(-1 * x[0] - 2 * x[1] - 3 * x[2])
>>> _ = cqm.add_constraint(x[0] + x[1] + x[2] == 1, label="one")
>>> sampleset = PenaltyComposite(SimulatedAnnealingSampler()).sample_cqm(cqm, num_reads=20, seed=1)
>>> best = sampleset.filter(lambda row: row.is_feasible).first  # energy is the objective: filter
>>> {v: int(s) for v, s in best.sample.items()}, float(best.energy)
({'a': 0, 'b': 0, 'c': 1}, -3.0)
"""

from __future__ import annotations

from typing import Any

import dimod
import numpy as np

from qvision.params import Multipliers
from qvision.plugins_api.annealing import schedule_parameters
from qvision.plugins_api.result import Result
from qvision.program.binary_program import BinaryProgram
from qvision.program.formats import from_bqm, from_cqm
from qvision.solving.multipliers import sample_penalised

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
    over the model's own variables, with ``is_feasible`` and ``objective`` vectors. A CQM's
    energy is its objective (dimod's rule), so the lowest read may break a constraint:
    ``sampleset.filter(lambda row: row.is_feasible).first`` is the best feasible one.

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
        return sample_penalised(program, multipliers, lambda part, bqm: self._sample_bqm(part, bqm, parameters))

    def _sample_bqm(self, program: BinaryProgram, bqm, parameters: dict) -> Result:
        """The child's answer for one penalised BQM, with the program's schedule and warm
        start where the child takes them and the caller left them out."""
        takes = self.child.parameters
        # A qvision solver says whether beta_range is an annealing schedule (openjij's SQA
        # reads its end as a fixed β); any other child: whether it takes one at all.
        schedule = getattr(self.child, "temperature_schedule", "beta_range" in takes)
        cooling = getattr(self.child, "warm_start_cooling", None) if "start_beta_range" in takes else None
        added = schedule_parameters(program, bqm, parameters, schedule=schedule, warm_cooling=cooling,
                                    initial_states="initial_states" in takes)
        return Result.from_sampleset(self.child.sample(bqm, **parameters, **added), program)

    def sample_cqm(self, cqm: dimod.ConstrainedQuadraticModel, *, multipliers=None,
                   **parameters: Any) -> dimod.SampleSet:
        """Sample a CQM of binary variables (see :func:`~qvision.program.formats.from_cqm`)."""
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
        result = sample_penalised(from_bqm(binary), np.zeros(0),
                                  lambda part, model: self._sample_bqm(part, model, parameters))
        sampleset = dimod.SampleSet.from_samples_bqm((result.samples.astype(np.int8), result.variables), binary,
                                                     num_occurrences=result.num_occurrences, info=dict(result.info))
        return sampleset if bqm.vartype is dimod.BINARY else sampleset.change_vartype(dimod.SPIN, inplace=False)
