"""The contract every problem family fulfils, and reading problems back from JSON."""

from __future__ import annotations

import abc
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .errors import QvisionError, ValidationError
from .files import parse_json, read_text, write_text_atomic
from .jsonable import jsonable
from .program import BinaryProgram

if TYPE_CHECKING:
    from .budget import ProblemSize

__all__ = ["Problem", "load", "FORMAT"]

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


def load(source: str | Path) -> Problem:
    """Read a problem saved with :meth:`Problem.to_json`, from a path or a JSON string.

    A string is a path when a file of that name exists (even one whose name starts with
    ``{``); otherwise a string starting with ``{`` is read as the JSON itself.
    """
    from .registry import get_problem_class

    text = str(source)
    path = Path(text) if len(text) < 4096 and "\n" not in text else None
    fix = "give the file written by problem.to_json(path)"
    is_json = text.lstrip().startswith("{")
    if path is not None and (path.exists() or not is_json):
        text = read_text(path, "problem file", fix)  # a folder, a FIFO, not UTF-8: one line each
    where = path if path is not None and path.is_file() else "the problem JSON"
    document = parse_json(text, "problem file", where, "write it with problem.to_json(path)")
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise ValidationError("problem file", f"{where} lacks \"format\": \"{FORMAT}\"",
                              "write it with problem.to_json(path)")
    if not isinstance(document.get("kind"), str) or not document["kind"]:
        raise ValidationError("problem file", f"{where} has no \"kind\" (the problem family's name)",
                              "write it with problem.to_json(path); `qvision problems` lists the kinds")
    cls = get_problem_class(document["kind"])
    version = document.get("version")
    if version != VERSION:
        raise ValidationError("problem file", f"{where} has version {version!r}; this qvision "
                              f"reads version {VERSION}", "write it again with this qvision's "
                              "problem.to_json(path), or upgrade qvision")
    data = document.get("data")
    if not isinstance(data, dict):
        raise ValidationError("problem file", f"{where} has no \"data\" object",
                              "write it with problem.to_json(path)")
    try:
        return cls.from_dict(data)
    except (ValueError, TypeError, KeyError) as error:
        if isinstance(error, QvisionError):
            raise
        raise ValidationError("problem file", f"{where} holds malformed {cls.kind} data "
                              f"({type(error).__name__}: {error})",
                              "write it with problem.to_json(path)") from None
