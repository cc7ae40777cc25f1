"""A solved problem: the raw result, its decoded best answer, and what post-processors added."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from qvision.errors import MissingExtraError
from qvision.plugins_api.result import Result
from qvision.program.binary_program import BinaryProgram

__all__ = ["Solution", "connect_registry"]

# How a solution finds post-processors by name: the registry, which sits above this module,
# connects itself when it loads (connect_registry), so no import runs the other way.
_registry: dict[str, Callable] = {}


def connect_registry(get_postprocessor: Callable[[str], type],
                     accessors: Callable[[], dict[str, tuple[str, Callable]]]) -> None:
    """Let solutions look post-processors and their accessors up by name."""
    _registry.update(get_postprocessor=get_postprocessor, accessors=accessors)


@dataclass
class Solution:
    """The outcome of :func:`qvision.solve`.

    Attributes
    ----------
    problem : Problem or None
        The declared problem (``None`` when a bare program was solved).
    program : BinaryProgram
        What the problem compiled to.
    result : Result
        Every sample the solver returned.
    extras : dict
        What each post-processor added, under its name. Post-processors also register
        accessors, so ``solution.posterior`` reads the ``boltzmann`` extra, for example;
        an accessor of a post-processor that did not run raises :class:`MissingExtraError`.

    Examples
    --------
    >>> import numpy as np, qvision
    >>> from qvision.problems import BalancedKMeans
    >>> problem = BalancedKMeans(np.array([[0.0, 0], [0, 1], [5, 0], [5, 1]]), sizes=(2, 2))
    >>> solution = qvision.solve(problem, solver="exhaustive")
    >>> solution.best.labels.tolist(), solution.objective, solution.best_sample.tolist()[:4]
    ([0, 0, 1, 1], 2.0, [1, 1, 0, 0])
    >>> solution.posterior  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    qvision.errors.MissingExtraError: ...boltzmann...
    """

    problem: Any
    program: BinaryProgram
    result: Result
    extras: dict[str, Any] = field(default_factory=dict)

    def with_extra(self, name: str, value: Any, *, result: Result | None = None) -> "Solution":
        """A copy with ``extras[name] = value`` (and a new result, when given)."""
        return replace(self, result=self.result if result is None else result,
                       extras={**self.extras, name: value})

    def extra_of_type(self, kind: type) -> Any:
        """The most recent extra that is an instance of ``kind``, or ``None``."""
        for value in reversed(list(self.extras.values())):
            if isinstance(value, kind):
                return value
        return None

    def reports(self) -> dict[str, dict[str, Any]]:
        """Every extra as JSON data, by post-processor name (what the CLI prints)."""
        get_postprocessor = _registry["get_postprocessor"]
        return {name: get_postprocessor(name).report(value, self)
                for name, value in self.extras.items()}

    def __getattr__(self, name: str) -> Any:
        # Only reached when ordinary lookup fails: the accessors post-processors register.
        if name.startswith("_"):
            raise AttributeError(name)
        table = _registry["accessors"]() if _registry else {}
        if name not in table:
            raise AttributeError(f"'Solution' object has no attribute {name!r}")
        owner, accessor = table[name]
        if owner not in self.extras:
            raise MissingExtraError(f"solution.{name} comes from the post-processor {owner!r}, "
                                    f"which did not run; solve with post=[..., {owner!r}]")
        return accessor(self, self.extras[owner])

    @property
    def feasible(self) -> bool:
        """Whether any returned sample satisfies every constraint."""
        return self.result.best_index is not None

    @property
    def best_sample(self) -> np.ndarray | None:
        """The feasible sample with the lowest objective, or ``None``."""
        index = self.result.best_index
        return None if index is None else self.result.samples[index]

    @cached_property
    def best(self) -> Any:
        """The decoded best feasible answer, or ``None`` when no sample is feasible.

        Nothing is invented: without a feasible sample there is no answer.
        """
        sample = self.best_sample
        if sample is None:
            return None
        return sample if self.problem is None else self.problem.decode(sample)

    @property
    def objective(self) -> float | None:
        """Objective of :attr:`best`, or ``None`` when no sample is feasible."""
        index = self.result.best_index
        return None if index is None else float(self.result.objectives[index])

    @property
    def info(self) -> dict[str, Any]:
        return self.result.info

    @property
    def message(self) -> str:
        """One line saying what was found."""
        info = self.result.info
        solver = info.get("solver", "solver")
        rounds = info.get("multiplier_rounds", 1)
        # The answer's own round: with several multiplier rounds, the round it came from.
        where = (f" in multiplier round {info.get('multiplier_round', rounds)} of {rounds}"
                 if rounds > 1 else "")
        if self.feasible:
            return (f"{solver}: best feasible objective {self.objective:.6g}{where} "
                    f"({self.result.feasible_fraction:.1%} of its {self.result.num_reads} reads feasible)")
        if info.get("status") == "time_limit":
            limit = info.get("parameters", {}).get("time_limit")
            within = f" of {limit:g} s" if isinstance(limit, (int, float)) else ""
            return (f"{solver}: stopped at its time limit{within} before it found a feasible "
                    "answer; raise time_limit")
        return (f"{solver}: no feasible sample among {self.result.num_reads} reads; raise the "
                "penalty multipliers or the number of reads, or use an exact solver")

    def __repr__(self) -> str:
        return f"Solution({self.message})"
