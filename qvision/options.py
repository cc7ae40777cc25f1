"""One declaration of a function's options: its defaults and checks in Python, its flags
on the command line.

A family that offers a long-running job both as a function and as a command declares
its options once, as :mod:`qvision.params` declarations with a flag each, and lets the
declaration drive the rest: the function's keyword defaults read :meth:`Options.defaults`,
the function checks what it is given with :meth:`Options.resolve` (one
:class:`~qvision.ParameterError` line naming the option and its rule), and the command
adds its arguments with :meth:`Options.add_arguments` and reads them back with
:meth:`Options.from_args`; :meth:`Options.config_class` makes the frozen dataclass that
carries a run's options, and :meth:`Options.signature` the function's signature. No default
or range is written twice.

>>> import argparse
>>> from qvision.params import Bool, Int
>>> options = Options("demo", {
...     "window": Option(Int(30, low=2, doc="frames per window"), "--window"),
...     "fill": Option(Bool(True, doc="fill gaps"), "--no-fill"),
... })
>>> parser = argparse.ArgumentParser()
>>> options.add_arguments(parser)
>>> options.from_args(parser.parse_args(["--window", "12", "--no-fill"]))
{'window': 12, 'fill': False}
>>> options.resolve({"window": 12})
{'window': 12, 'fill': True}
>>> Config = options.config_class("Config")
>>> Config(window=12)
Config(window=12, fill=True)
>>> Config(window=1)
Traceback (most recent call last):
...
qvision.errors.ParameterError: function 'demo' parameter window: is 1; use an integer >= 2
>>> Config(windw=12)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
qvision.errors.UnknownParameterError: unknown parameter 'windw' of function 'demo' (did you mean 'window'?)...
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from qvision.errors import UnknownParameterError
from qvision.params import Bool, Choice, Param, _Reject, resolve_parameters

__all__ = ["Option", "Options"]


@dataclass(frozen=True)
class Option:
    """A declared option and its command-line flag.

    Parameters
    ----------
    param : Param
        Its type, range, default and one-line doc.
    flag : str, optional
        Its flag (``"--max-gap"``); ``None`` for an option of the Python API only. A
        :class:`~qvision.params.Bool` that defaults to true takes a flag that turns it off
        (``"--no-fill"``); one that defaults to false, a flag that turns it on.
    aliases : tuple of str
        Other spellings of the flag.
    metavar : str, optional
        How the help shows the flag's value.
    """

    param: Param
    flag: str | None = None
    aliases: tuple[str, ...] = ()
    metavar: str | None = None


class Options:
    """The options of one function (``name`` in error messages) as a mapping of
    :class:`Option`; see the module docstring."""

    category = "function"  # errors read "function 'name' parameter key: ..."

    def __init__(self, name: str, options: Mapping[str, Option]):
        self.name = name
        self.options = dict(options)

    def declared_parameters(self) -> dict[str, Param]:
        """The declarations, by option name (what :func:`~qvision.params.resolve_parameters` reads)."""
        return {name: option.param for name, option in self.options.items()}

    def defaults(self) -> dict[str, Any]:
        """Every option's default."""
        return {name: option.param.default for name, option in self.options.items()}

    def resolve(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Every option: the given ``values`` checked and converted, the rest at their defaults.

        Raises
        ------
        UnknownParameterError
            For a name that is not an option (with the closest one).
        ParameterError
            For a value its declaration refuses.
        """
        return resolve_parameters(self, values)

    def check(self, values: Mapping[str, Any], function: str | None = None) -> dict[str, Any]:
        """The given ``values`` only, checked and converted (no defaults added); the same
        errors as :meth:`resolve`, naming ``function`` where another function than
        :attr:`name` shares these options."""
        declared = self.declared_parameters()
        owner = f"{self.category} {(function or self.name)!r}"
        unknown = [name for name in values if name not in declared]
        if unknown:
            raise UnknownParameterError(owner, unknown[0], declared)
        return {name: declared[name].ensure(value, owner, name) for name, value in values.items()}

    def config_class(self, class_name: str, doc: str | None = None) -> type:
        """A frozen dataclass with one field per option, defaulting to its declaration; making
        one checks and converts every field (a :class:`~qvision.ParameterError` naming the
        option and its rule), and ``config.replace(**changes)`` checks the changes."""
        declared = self

        def __post_init__(config) -> None:
            # a declared default is valid by its declaration; every other value is checked
            given = {name: getattr(config, name) for name, option in declared.options.items()
                     if getattr(config, name) is not option.param.default}
            for name, value in declared.check(given).items():
                object.__setattr__(config, name, value)

        def replace(config, **changes):
            return declared.changed(config, changes)

        fields = [(name, Any, dataclasses.field(default=option.param.default))
                  for name, option in self.options.items()]
        namespace = {"__post_init__": __post_init__, "replace": replace, "options": self,
                     "__doc__": doc or f"The options of {self.name}, checked (see its Options)."}
        cls = dataclasses.make_dataclass(class_name, fields, frozen=True, namespace=namespace)
        made = cls.__init__

        def __init__(config, *args, **values) -> None:
            unknown = {name: value for name, value in values.items() if name not in declared.options}
            declared.check(unknown)  # a misspelt option: one line with the closest name
            made(config, *args, **values)

        cls.__init__ = __init__
        return cls

    def changed(self, config, changes: Mapping[str, Any], function: str | None = None):
        """A copy of ``config`` (made by :meth:`config_class`) with ``changes``, only they
        checked: the config is valid already (refusals name ``function``, as :meth:`check`)."""
        changed = copy.copy(config)
        for name, value in self.check(changes, function).items():
            object.__setattr__(changed, name, value)
        return changed

    def signature(self, leading: list[inspect.Parameter], trailing: list[inspect.Parameter] = ()
                  ) -> inspect.Signature:
        """A function's signature: ``leading`` parameters, every option as a keyword with its
        declared default, then ``trailing`` ones (a ``**kwargs``)."""
        options = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option.param.default)
                   for name, option in self.options.items()]
        return inspect.Signature([*leading, *options, *trailing])

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """One argument per option with a flag, its default and rule in the help."""
        for name, option in self.options.items():
            if option.flag is None:
                continue
            param, flags = option.param, (option.flag, *option.aliases)
            if isinstance(param, Bool):
                # The flag flips the option; "%(default).0s" prints nothing and stops the
                # help formatter adding a "default: True" that would read as the flag's.
                state = "on, this turns it off" if param.default else "off, this turns it on"
                parser.add_argument(*flags, dest=name, action="store_false" if param.default else "store_true",
                                    default=param.default, help=f"{param.doc} ({state})%(default).0s")
            else:
                metavar = option.metavar or (
                    "{" + ",".join(param.choices) + "}" if isinstance(param, Choice) else None)
                parser.add_argument(*flags, dest=name, type=_argument_type(param), default=param.default,
                                    metavar=metavar, help=param.doc)

    def from_args(self, args: argparse.Namespace) -> dict[str, Any]:
        """The values of every flagged option in parsed ``args``."""
        return {name: getattr(args, name) for name, option in self.options.items() if option.flag}


def _argument_type(param: Param):
    """An argparse ``type`` reading text by ``param``'s declaration, refusing with its rule."""
    def convert(text: str) -> Any:
        try:
            return param.parse(text)
        except _Reject:
            close = getattr(param, "suggestion", lambda value: None)(text)
            hint = f" (did you mean {close!r}?)" if close else ""
            raise argparse.ArgumentTypeError(f"{text!r} is not {param.rule()}{hint}") from None
    convert.__name__ = param.rule()  # what argparse names in its own messages
    return convert
