"""A program compiled the first time something reads it.

:func:`qvision.solve` hands one to a solver that declares ``reads_program = False`` (the
``viterbi`` solver decodes the problem's chain and never looks at the couplings), so a
solve whose solver and post-processors never read the program does not pay to build it:
on a 50-step lane trajectory the compile was three quarters of the solve. Anything that
does read it (a post-processor, the user's ``solution.program``) compiles it then, once,
and from then on it is the compiled program.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence

from qvision.errors import PluginError
from qvision.program.binary_program import BinaryProgram

__all__ = ["DeferredProgram"]


class DeferredProgram(BinaryProgram):
    """A :class:`BinaryProgram` built by ``compile()`` on first use.

    Parameters
    ----------
    compile : callable
        Builds the program (a problem's ``compile``).
    variables : sequence of hashable, optional
        The program's variable labels where they are known without compiling; reading
        them then compiles nothing. The compiled program must have the same labels.

    Examples
    --------
    >>> import qvision
    >>> calls = []
    >>> def build():
    ...     calls.append(1)
    ...     return qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0])
    >>> program = DeferredProgram(build, ["a", "b"])
    >>> program.variables, program.compiled, len(calls)
    (['a', 'b'], False, 0)
    >>> program.objective([[0, 1]]).tolist(), program.compiled, len(calls)
    ([-1.0], True, 1)
    """

    def __init__(self, compile: Callable[[], BinaryProgram], variables: Sequence[Hashable] | None = None):
        # BinaryProgram.__init__ is not run: every attribute it would set arrives with the
        # compiled program, and reading any of them before that compiles it (__getattr__).
        self.__dict__["_compile"] = compile
        self.__dict__["compile_time"] = None
        if variables is not None:
            self.__dict__["variables"] = list(variables)

    @property
    def compiled(self) -> bool:
        """Whether the program has been built."""
        return "_compile" not in self.__dict__

    def __getattr__(self, name: str):
        # Reached only for attributes not set yet, i.e. the compiled program's own.
        if name.startswith("__") or "_compile" not in self.__dict__:
            raise AttributeError(f"'{type(self).__name__}' object has no attribute {name!r}")
        self.materialise()
        try:
            return self.__dict__[name]
        except KeyError:
            raise AttributeError(f"'{type(self).__name__}' object has no attribute {name!r}") from None

    def materialise(self) -> "DeferredProgram":
        """Compile now, if not done yet; returns the program itself."""
        build = self.__dict__.get("_compile")
        if build is None:
            return self
        start = time.perf_counter()
        program = build()
        elapsed = time.perf_counter() - start
        if not isinstance(program, BinaryProgram):
            raise PluginError(f"{getattr(build, '__qualname__', build)!r} returned "
                              f"{type(program).__name__}, not a BinaryProgram")
        known = self.__dict__.get("variables")
        if known is not None and known != list(program.variables):
            raise PluginError(f"{getattr(build, '__qualname__', build)!r} compiled variables other than "
                              "the labels its problem gave beforehand (variable_labels)")
        self.__dict__.update(program.__dict__)
        self.__dict__["compile_time"] = elapsed
        del self.__dict__["_compile"]
        return self

    def __getstate__(self):  # a copy or a pickle carries the compiled program, not the recipe
        return dict(self.materialise().__dict__)

    def __setstate__(self, state):
        self.__dict__.update(state)

    def __repr__(self) -> str:
        if self.compiled:
            return super().__repr__()
        known = self.__dict__.get("variables")
        size = "" if known is None else f"{len(known)} variables, "
        return f"DeferredProgram({size}compiled when first read)"
