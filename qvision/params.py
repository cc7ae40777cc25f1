"""Declared plugin parameters: types, ranges and choices, checked before ``run``.

A plugin lists its parameters next to ``run`` (as scikit-learn's
``_parameter_constraints`` do)::

    parameters = {
        "num_reads": Int(100, low=1, doc="independent annealing runs"),
        "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True),
        "formulation": Choice("epigraph", ("epigraph", "linearised")),
    }

One validator (:func:`resolve_parameters`) checks every value a user passes, from Python,
a bench spec or ``--param``, and fills in the defaults; a value it refuses raises a
:class:`ParameterError` naming the plugin, the parameter, the value and the rule.
``--param`` text is converted by the declared type (:meth:`Param.parse`), not guessed.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from qvision.errors import ParameterError, UnknownParameterError, ValidationError

__all__ = ["Param", "Int", "Float", "Bool", "Choice", "Seq", "Text", "Typed", "OneOf", "Multipliers",
           "ParameterError", "resolve_parameters", "check_given", "parse_assignments"]

_NONE_WORDS = ("none", "null")
_UNSET = object()  # no default given: an inner declaration (a list item, an alternative)


class _Reject(Exception):
    """Internal: a value does not satisfy a rule."""


class Param:
    """One declared parameter: a default, a rule, and how to read it from text.

    Subclasses implement :meth:`_check` (convert or raise ``_Reject``), :meth:`rule` and
    :meth:`_parse`. ``optional=True`` also accepts ``None`` (and ``none`` on the command line).
    """

    def __init__(self, default: Any = _UNSET, *, optional: bool = False, doc: str = ""):
        self.default = None if default is _UNSET else default
        self.optional = optional or default is None  # a default of None accepts None
        self.doc = doc

    def is_default(self, value: Any) -> bool:
        """Whether ``value`` leaves the parameter at its default: ``None`` (not given), or a
        scalar equal to the default (``"auto"`` for multipliers)."""
        if value is None:
            return True
        scalar = isinstance(value, (str, bool, int, float))
        return scalar and type(value) is type(self.default) and value == self.default

    # ---- what subclasses provide
    def _check(self, value: Any) -> Any:
        raise NotImplementedError

    def _rule(self) -> str:
        raise NotImplementedError

    def _parse(self, text: str) -> Any:
        return text

    def _bad_examples(self) -> list[Any]:
        return []

    # ---- the public contract
    def rule(self) -> str:
        """The rule in words, e.g. ``an integer >= 1``."""
        return self._rule() + (" or None" if self.optional else "")

    def check(self, value: Any) -> Any:
        """The value, converted to its canonical type; raises ``_Reject`` when it is invalid."""
        if value is None:
            if self.optional:
                return None
            raise _Reject
        return self._check(value)

    def parse(self, text: str) -> Any:
        """Read a command-line value by the declared type (raises ``_Reject``)."""
        if self.optional and text.strip().lower() in _NONE_WORDS:
            return None
        return self.check(self._parse(text.strip()))

    def ensure(self, value: Any, owner: str, name: str) -> Any:
        """``value`` checked and converted, or a :class:`ParameterError` naming ``owner``'s
        parameter ``name``, the value and the rule (with the closest choice, if any)."""
        try:
            return self.check(value)
        except _Reject:
            raise _error(owner, name, value, self) from None

    def invalid_examples(self) -> list[Any]:
        """Values this declaration must refuse (wrong type, out of range, not a choice)."""
        examples = [object()] + self._bad_examples()
        if not self.optional:
            examples.append(None)
        return examples


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else f"{value:g}"


def _json(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        raise _Reject from None


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


class _Range(Param):
    kind = "a number"
    convert = float

    def _parse(self, text):
        try:
            return type(self).convert(text)
        except ValueError:
            raise _Reject from None

    def __init__(self, default=_UNSET, *, low=None, high=None, low_open=False, high_open=False,
                 **kwargs):
        super().__init__(default, **kwargs)
        self.low, self.high, self.low_open, self.high_open = low, high, low_open, high_open

    def _in_range(self, value):
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise _Reject
        if self.high is not None and (value > self.high or (self.high_open and value == self.high)):
            raise _Reject
        return value

    def _rule(self) -> str:
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {_number(self.low)}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {_number(self.high)}")
        return self.kind + (" " + " and ".join(parts) if parts else "")

    def _bad_examples(self) -> list[Any]:
        out: list[Any] = ["abc", True, [1]]
        if self.low is not None:
            out.append(self.low - 1 if not self.low_open else self.low)
        if self.high is not None:
            out.append(self.high + 1 if not self.high_open else self.high)
        return out


class Int(_Range):
    """An integer (``bool`` and fractional numbers are refused)."""

    kind = "an integer"
    convert = int

    def _check(self, value):
        if not _is_number(value) or not float(value).is_integer():
            raise _Reject
        return self._in_range(int(value))

    def _bad_examples(self):
        return super()._bad_examples() + [2.5]


class Float(_Range):
    """A finite real number (integers are accepted and converted); ``infinite=True`` also
    accepts ``±inf`` (a size cap that may be "never"), never NaN."""

    kind = "a number"
    convert = float

    def __init__(self, default=_UNSET, *, infinite: bool = False, **kwargs):
        super().__init__(default, **kwargs)
        self.infinite = infinite

    def _check(self, value):
        if not _is_number(value) or np.isnan(value) or not (self.infinite or math.isfinite(float(value))):
            raise _Reject
        return self._in_range(float(value))

    def _rule(self) -> str:
        rule = super()._rule()
        return rule + " (inf allowed)" if self.infinite else rule.replace("a number", "a finite number", 1)

    def _bad_examples(self):
        return super()._bad_examples() + [float("nan")] + ([] if self.infinite else [float("inf")])


class Bool(Param):
    """``True`` or ``False`` (``true``/``false``, ``yes``/``no``, ``1``/``0`` from text)."""

    _WORDS = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}

    def _check(self, value):
        if not isinstance(value, (bool, np.bool_)):
            raise _Reject
        return bool(value)

    def _rule(self):
        return "true or false"

    def _parse(self, text):
        try:
            return self._WORDS[text.lower()]
        except KeyError:
            raise _Reject from None

    def _bad_examples(self):
        return ["maybe", 2, 0.5]


class Choice(Param):
    """One of a fixed set of strings."""

    def __init__(self, default, choices: Sequence[str], **kwargs):
        super().__init__(default, **kwargs)
        self.choices = tuple(choices)

    def _check(self, value):
        if not isinstance(value, str) or value not in self.choices:
            raise _Reject
        return value

    def _rule(self):
        return "one of " + ", ".join(repr(c) for c in self.choices)

    def suggestion(self, value: Any) -> str | None:
        close = difflib.get_close_matches(str(value), self.choices, n=1)
        return close[0] if close else None

    def _bad_examples(self):
        return [self.choices[0] + "x", 3]


class Seq(Param):
    """A list of values of one declared kind, optionally of a fixed length."""

    def __init__(self, item: Param, *, length: int | None = None, default=_UNSET,
                 increasing: bool = False, **kwargs):
        super().__init__(default, **kwargs)
        self.item, self.length, self.increasing = item, length, increasing

    def _check(self, value):
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
            raise _Reject
        if self.length is not None and len(value) != self.length:
            raise _Reject
        checked = [self.item.check(v) for v in value]
        if self.increasing and any(b < a for a, b in zip(checked, checked[1:])):
            raise _Reject  # e.g. a schedule [hot, cold] written the wrong way round
        return checked

    def _rule(self):
        count = f"{self.length} " if self.length is not None else ""
        order = ", in increasing order" if self.increasing else ""
        return f"a list of {count}values, each {self.item.rule()}{order}"

    def _parse(self, text):
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = [part for part in text.split(",") if part]
            return [self.item._parse(part.strip()) for part in value]
        return value

    def _bad_examples(self):
        return ["abc", [object()] * (self.length or 1), [None] * (self.length or 1)] + (
            [[1] * (self.length + 1)] if self.length else [])


class Text(Param):
    """A non-empty string, taken from the command line as written (a name, a path)."""

    def _check(self, value):
        if not isinstance(value, str) or not value.strip():
            raise _Reject
        return value

    def _rule(self):
        return "a non-empty string"

    def _bad_examples(self):
        return ["", 3, ["a"]]


class Typed(Param):
    """A value of one of the given Python types, checked further by the plugin itself
    (for structured inputs such as an embedding)."""

    def __init__(self, types: tuple[type, ...], default=_UNSET, *, rule: str, **kwargs):
        super().__init__(default, **kwargs)
        self.types, self._text = types, rule

    def _check(self, value):
        if not isinstance(value, self.types):
            raise _Reject
        return value

    def _rule(self):
        return self._text

    def _parse(self, text):
        return _json(text)

    def _bad_examples(self):
        return ["abc", 3]


class OneOf(Param):
    """Any of several declarations (the first that accepts the value wins)."""

    def __init__(self, default, *alternatives: Param, **kwargs):
        super().__init__(default, **kwargs)
        self.alternatives = alternatives

    def _check(self, value):
        for alternative in self.alternatives:
            try:
                return alternative.check(value)
            except _Reject:
                continue
        raise _Reject

    def parse(self, text):
        if self.optional and text.strip().lower() in _NONE_WORDS:
            return None
        for alternative in self.alternatives:
            try:
                return alternative.parse(text)
            except _Reject:
                continue
        raise _Reject

    def _rule(self):
        return " or ".join(a.rule() for a in self.alternatives)

    def _bad_examples(self):
        return [[object()], "abc", -1]


class Multipliers(Param):
    """Penalty multipliers: ``"auto"`` (estimated, then raised while they do not hold; see
    :mod:`qvision.solving.multipliers`), ``"provable"`` (the bound that makes the feasible optimum
    the ground state), a number >= 0, one per penalty row, or a mapping by row name.

    The per-row length is checked by :meth:`BinaryProgram.multiplier_vector`, which knows
    the rows. ``None`` means the default, ``"auto"``.
    """

    STRATEGIES = ("auto", "provable")

    def __init__(self, **kwargs):
        super().__init__("auto", optional=True, **kwargs)

    def _check(self, value):
        if isinstance(value, str):
            if value not in self.STRATEGIES:
                raise _Reject
            return value
        values = list(value.values()) if isinstance(value, Mapping) else (
            [value] if _is_number(value) else value)
        if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)):
            raise _Reject
        if not all(_is_number(v) and math.isfinite(float(v)) and v >= 0 for v in values):
            raise _Reject
        if isinstance(value, Mapping):
            return {str(k): float(v) for k, v in value.items()}
        return float(value) if _is_number(value) else np.asarray(values, dtype=np.float64)

    def _rule(self):
        return ("'auto', 'provable', a number >= 0, a list with one such number per penalty "
                "row, or a mapping from row name to number")

    def _parse(self, text):
        return text if text in self.STRATEGIES else _json(text)

    def suggestion(self, value: Any) -> str | None:
        close = difflib.get_close_matches(str(value), self.STRATEGIES, n=1)
        return close[0] if close else None

    def _bad_examples(self):
        return ["abc", "autoo", -1.0, [1.0, -2.0], {"row": "x"}, float("inf")]


def _describe_owner(plugin) -> str:
    return f"{plugin.category} {plugin.name!r}"


def _declared(plugin) -> Mapping[str, Param]:
    return plugin.declared_parameters()


def resolve_parameters(plugin, params: Mapping[str, Any]) -> dict[str, Any]:
    """Every declared parameter of ``plugin``: the given values, checked, and the defaults.

    Raises
    ------
    UnknownParameterError
        For a name the plugin does not declare (with the closest valid name).
    ParameterError
        For a value of the wrong type, out of range, or not one of the choices.
    """
    declared = _declared(plugin)
    given = check_given(plugin, params, declared)
    return {key: given[key] if key in given else param.default for key, param in declared.items()}


def check_given(plugin, params: Mapping[str, Any], declared: Mapping[str, Param] | None = None
                ) -> dict[str, Any]:
    """Only the given ``params`` of ``plugin``, checked and converted (no defaults filled in):
    what a change to parameters resolved before needs checking. Raises as
    :func:`resolve_parameters` does."""
    declared = _declared(plugin) if declared is None else declared
    owner = _describe_owner(plugin)
    for key in params:
        if key not in declared:
            raise UnknownParameterError(owner, key, declared)
    return {key: declared[key].ensure(value, owner, key) for key, value in params.items()}


def _error(owner: str, key: str, value: Any, param: Param) -> ParameterError:
    error = ParameterError(owner, key, value, param.rule())
    suggestion = getattr(param, "suggestion", lambda v: None)(value)
    if suggestion:
        error.args = (error.args[0] + f" (did you mean {suggestion!r}?)",)
    return error


def parse_assignments(pairs: Sequence[str], plugin, flag: str = "--param") -> dict[str, Any]:
    """``["num_reads=200", "seed=1"]`` -> values converted by ``plugin``'s declarations."""
    declared = _declared(plugin)
    owner = _describe_owner(plugin)
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValidationError(flag, f"{pair!r} is not key=value",
                                  f"write parameters as {flag} name=value")
        if key not in declared:
            raise UnknownParameterError(owner, key, declared)
        try:
            out[key] = declared[key].parse(text)
        except _Reject:
            raise _error(owner, key, _as_typed(text), declared[key]) from None
    return out


def _as_typed(text: str) -> Any:
    """A refused command-line value as the user meant it: ``0`` rather than ``'0'``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        return text
    return value if _is_number(value) else text
