"""Heavy libraries loaded on first use, so that listing solvers or printing ``--help`` does
not pay for dimod and scipy (together about 0.7 s) before any work asks for them.

``sp = lazy_module("scipy.sparse")`` at the top of a module stands where ``import
scipy.sparse as sp`` would: the name is bound at import, the library is executed the first
time an attribute of it is read. Only for required dependencies: an optional one is checked
with :meth:`qvision.Solver.require`, or imported where it is used by :func:`optional_module`.

>>> special = lazy_module("scipy.special")
>>> float(special.logsumexp([0.0, 0.0]))  # the first attribute read loads it
0.6931471805599453
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

from qvision.errors import MissingDependencyError

__all__ = ["lazy_module", "lazy_exports", "optional_module"]


def optional_module(name: str, needed_for: str, extra: str = ""):
    """The optional module ``name``, imported now; if it is not installed, a
    :class:`~qvision.errors.MissingDependencyError` saying what ``needed_for`` needs and the
    ``pip install 'qvision[extra]'`` that brings it.

    >>> optional_module("json", "reading settings").dumps([1])
    '[1]'
    """
    try:
        return importlib.import_module(name)
    except ImportError:
        raise MissingDependencyError(needed_for, name, extra) from None


class _Deferred:
    """Stands for a module until an attribute of it is read; then imports it, once.

    Not a ``LazyLoader`` module: those load on any attribute read, ``__class__`` included,
    so pluggy's scan of a plugin module (``isinstance`` on every global) would load them all.
    """

    __slots__ = ("_name", "_module")

    def __init__(self, name: str):
        self._name = name
        self._module = None

    def __getattr__(self, attribute: str):
        if self._module is None:
            self._module = importlib.import_module(self._name)
        # From now on the reading module's global names the module itself, so later reads
        # are plain attribute reads, not a call here each time.
        names = sys._getframe(1).f_globals
        for key, value in list(names.items()):
            if value is self:
                names[key] = self._module
        return getattr(self._module, attribute)

    def __repr__(self) -> str:
        state = "loaded" if self._module is not None else "not loaded yet"
        return f"<module {self._name!r} ({state}, via qvision.lazy)>"


def lazy_module(name: str):
    """The module ``name``, imported on the first attribute read (see the module docstring).

    A missing module is an error at once, not at first use.
    """
    if name in sys.modules:
        return sys.modules[name]
    if importlib.util.find_spec(name) is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    return _Deferred(name)


def lazy_exports(package: str, homes: dict[str, str]):
    """A module's ``__getattr__`` and ``__dir__`` (PEP 562) that import each public name of
    ``package`` from its submodule when first asked for: ``homes`` maps a name to its
    submodule (or, with a dot in it, to a module by its full name). Use as
    ``__getattr__, __dir__ = lazy_exports(__name__, {...})``."""
    def __getattr__(name: str):
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home if "." in home else f"{package}.{home}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(homes))

    return __getattr__, __dir__
