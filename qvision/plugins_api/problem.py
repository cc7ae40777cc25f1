"""The contract every problem family fulfils (reading problems back: :mod:`qvision.solving.loading`)."""

from __future__ import annotations

import abc
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from qvision.files import write_text_atomic
from qvision.jsonable import jsonable
from qvision.program.binary_program import BinaryProgram

if TYPE_CHECKING:
    from qvision.plugins_api.budget import ProblemSize

__all__ = ["Problem", "FORMAT", "VERSION"]

FORMAT = "qvision-problem"
VERSION = 1


class Problem(abc.ABC):
    """A typed, validated combinatorial problem.

    Subclasses validate their inputs in ``__init__`` (raising
    :class:`~qvision.errors.ValidationError`), build a :class:`BinaryProgram` in
    :meth:`compile` and turn a sample back into a domain answer in :meth:`decode`.
    ``kind`` names the family in JSON files and in the problem registry.

    That is the whole contract. A plugin that needs more of a problem owns the protocol it
    reads, and a family opts in by defining its methods: ``feasible_chains`` for
    feasible-anneal (:mod:`qvision.moves`), the posterior hooks ``canonical``,
    ``posterior_temperature`` and ``agreement_marginals`` for boltzmann, ``item_answer``
    and ``intersect_answers`` for maxset (see those plugins' modules).

    Examples
    --------
    Pick the cheapest of some items (one binary variable each, exactly one chosen):

    >>> import numpy as np, qvision
    >>> class Cheapest(qvision.Problem):
    ...     kind = "cheapest-item"
    ...     def __init__(self, costs):
    ...         self.costs = np.asarray(costs, dtype=float)
    ...         if self.costs.ndim != 1 or not np.all(np.isfinite(self.costs)):
    ...             raise qvision.ValidationError("costs", "are not finite numbers", "give one cost per item")
    ...     def compile(self):
    ...         n = len(self.costs)
    ...         return (qvision.ProgramBuilder(range(n)).objective(linear=self.costs)
    ...                 .equal(np.ones((1, n)), 1, names="choose").build())
    ...     def decode(self, sample):
    ...         return int(np.flatnonzero(sample)[0])
    ...     def to_dict(self):
    ...         return {"costs": self.costs.tolist()}
    ...     @classmethod
    ...     def from_dict(cls, data):
    ...         return cls(data["costs"])
    >>> qvision.solve(Cheapest([3.0, 1.0, 2.0]), solver="exhaustive").best
    1
    """

    kind: ClassVar[str]

    @abc.abstractmethod
    def compile(self) -> BinaryProgram:
        """Build the binary program of this problem."""

    @abc.abstractmethod
    def decode(self, sample: np.ndarray) -> Any:
        """Turn one sample (program variable order) into the domain answer."""

    @abc.abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The problem's inputs as JSON-serialisable data."""

    @classmethod
    @abc.abstractmethod
    def from_dict(cls, data: dict[str, Any]) -> "Problem":
        """Rebuild a problem from :meth:`to_dict` output."""

    def size_estimate(self) -> "ProblemSize | None":
        """Variables, couplings and feasible states, estimated without compiling (``None``
        when the family cannot tell); solvers use it to refuse hopeless work early."""
        return None

    @classmethod
    def has_generator(cls) -> bool:
        """Whether the family overrides :meth:`generate` (bench grids need it)."""
        return cls.generate.__func__ is not Problem.generate.__func__

    @classmethod
    def generate(cls, *, seed: int | None = None, **params: Any) -> "Problem":
        """A random instance of this family (used by ``qvision bench`` problem grids)."""
        raise NotImplementedError(f"problem kind {cls.kind!r} has no instance generator")

    def answer_to_dict(self, answer: Any) -> Any:
        """A decoded answer as JSON-serialisable data (for the CLI)."""
        to_dict = getattr(answer, "to_dict", None)
        return jsonable(to_dict() if callable(to_dict) else answer)

    def to_json(self, path: str | Path | None = None) -> str:
        """Serialise the problem; write it to ``path`` when given. Read back with :func:`load`."""
        text = json.dumps({"format": FORMAT, "version": VERSION, "kind": self.kind,
                           "data": jsonable(self.to_dict())}, indent=1)
        if path is not None:
            write_text_atomic(Path(path), text)
        return text
