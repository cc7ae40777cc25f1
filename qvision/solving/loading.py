"""Reading a problem back from its JSON file: the family is found by kind in the registry.

It sits above the registry, as :class:`~qvision.Problem` sits below it: a problem writes
itself (:meth:`~qvision.Problem.to_json`), and this module finds the class that reads it.
"""

from __future__ import annotations

import difflib
from pathlib import Path

from qvision.errors import QvisionError, ValidationError
from qvision.files import parse_json, read_text
from qvision.plugins_api.problem import FORMAT, VERSION, Problem
from qvision.plugins_api.registry import get_problem_class

__all__ = ["load"]


def load(source: str | Path) -> Problem:
    """Read a problem saved with :meth:`Problem.to_json`, from a path or a JSON string.

    Parameters
    ----------
    source : str or Path
        A file written by ``problem.to_json(path)``, or that JSON itself. A string is a
        path when a file of that name exists (even one whose name starts with ``{``);
        otherwise a string starting with ``{`` is read as the JSON itself.

    Returns
    -------
    Problem
        An instance of the family named by the file's ``kind``, validated as when it was
        made.

    Raises
    ------
    ValidationError
        For a file that is missing, not JSON, not a problem file, of another version, or
        whose data the family refuses (each one line naming the fix).

    Examples
    --------
    >>> import numpy as np, qvision
    >>> from qvision.problems import BalancedKMeans
    >>> problem = BalancedKMeans(np.arange(8.0).reshape(4, 2), sizes=(2, 2))
    >>> qvision.load(problem.to_json()).sizes
    (2, 2)
    """
    text = str(source)
    path = Path(text) if len(text) < 4096 and "\n" not in text else None
    fix = "give the file written by problem.to_json(path)"
    is_json = text.lstrip().startswith("{")
    if path is not None and (_exists(path) or not is_json):
        text = read_text(path, "problem file", fix)  # a folder, a FIFO, not UTF-8: one line each
    where = path if path is not None and _exists(path) and path.is_file() else "the problem JSON"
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
        problem = cls.from_dict(data)
    except (ValueError, TypeError, KeyError) as error:
        if isinstance(error, QvisionError):
            raise
        raise ValidationError("problem file", f"{where} holds malformed {cls.kind} data "
                              f"({type(error).__name__}: {error})",
                              "write it with problem.to_json(path)") from None
    _refuse_unknown_keys(data, problem, where)
    return problem


def _exists(path: Path) -> bool:
    """Whether ``path`` names a file; a JSON text too long to be a file name names none."""
    try:
        return path.exists()
    except OSError:
        return False


def _refuse_unknown_keys(data: dict, problem: Problem, where) -> None:
    """A key the family does not write is one it does not read: a misspelt ``"bta"`` would
    otherwise run with the default ``beta``, without a word."""
    known = set(problem.to_dict())
    unknown = sorted(set(data) - known)
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(known), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValidationError("problem file", f"{where} has the {problem.kind} key {unknown[0]!r}{hint}, "
                              "which the family does not read", f"use its keys: {', '.join(sorted(known))}")
