"""Assemble a :class:`~qvision.BinaryProgram` block by block.

A family's ``compile`` states its objective, then its constraint blocks (each a sparse
matrix with its right-hand side and row names), then what it knows that helps solvers
(a feasible point, proven multipliers, a warm start); :meth:`ProgramBuilder.build`
stacks the blocks and checks everything at once, naming the field at fault.

>>> import numpy as np
>>> from qvision.program.builder import ProgramBuilder
>>> program = (ProgramBuilder(["a", "b", "c"])
...            .objective(linear=[1.0, -2.0, 0.5])
...            .equal([[1, 1, 1]], 1, names="pick")
...            .exclude([[0, 2]])
...            .hints(feasible_point=[0, 1, 0])
...            .build())
>>> program.constraint_names, program.objective(program.feasible_point).tolist()
(['pick[0]', 'excl0'], [-2.0])
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.binary_program import BinaryProgram
from qvision.program.spaces import FeasibleSpace

sp = lazy_module("scipy.sparse")

__all__ = ["ProgramBuilder"]

_HINTS = ("feasible_point", "multiplier_bound", "row_multipliers", "warm_start", "energy_resolution")


class _Block:
    """Rows of one kind, with their right-hand sides and names, stacked at build."""

    def __init__(self, kind: str):
        self.kind = kind
        self.matrices: list = []
        self.rhs: list[np.ndarray] = []
        self.names: list[str] = []

    def add(self, matrix, rhs, names, columns: int) -> None:
        matrix = sp.csr_matrix(matrix, dtype=np.float64)
        if matrix.shape[1] != columns:
            raise ValidationError(f"{self.kind} rows", f"have {matrix.shape[1]} columns for {columns} "
                                  "variables", "give one column per variable")
        rows = matrix.shape[0]
        rhs = np.broadcast_to(np.asarray(rhs, dtype=np.float64), (rows,)) if np.ndim(rhs) == 0 \
            else np.asarray(rhs, dtype=np.float64).reshape(-1)
        self.matrices.append(matrix)
        self.rhs.append(rhs)  # a wrong length is the program's error, naming the field
        self.names += _row_names(names, rows, self.kind, len(self.names))

    def stacked(self):
        if not self.matrices:
            return None, None, None
        return sp.vstack(self.matrices, format="csr"), np.concatenate(self.rhs), self.names


def _row_names(names, rows: int, kind: str, start: int) -> list[str]:
    """``names`` as a list: a string is a prefix (``point`` -> ``point[0]``, ...), ``None``
    numbers the rows on from the rows of that kind before (``eq3``, ``eq4``, ...)."""
    if names is None:
        return [f"{kind}{start + i}" for i in range(rows)]
    if isinstance(names, str):
        return [f"{names}[{i}]" for i in range(rows)]
    names = [str(n) for n in names]
    if len(names) != rows:
        raise ValidationError(f"{kind} names", f"has {len(names)} names for {rows} rows",
                              "give exactly one name per row, or a prefix")
    return names


class ProgramBuilder:
    """A :class:`~qvision.BinaryProgram` put together in steps; each step returns the builder.

    Parameters
    ----------
    variables : sequence of hashable
        One label per binary variable, in column order.

    Notes
    -----
    Row blocks of one kind stack in the order they are added. Row names are a list (one
    per row), a prefix (``"point"`` names the rows ``point[0]``, ``point[1]``, ...), or
    left out (``eq0``, ``eq1``, ... numbered across blocks).

    Examples
    --------
    Two points, two clusters, each point in one cluster (one-hot rows) and each cluster
    holding one point:

    >>> import numpy as np
    >>> variables = [(c, i) for c in range(2) for i in range(2)]
    >>> points = np.tile(np.eye(2), 2)           # row i: variables (0, i) and (1, i)
    >>> clusters = np.kron(np.eye(2), [1, 1])    # row c: variables (c, 0) and (c, 1)
    >>> program = (ProgramBuilder(variables).objective(linear=[0.0, 1.0, 1.0, 0.0])
    ...            .equal(points, 1, names="point").equal(clusters, 1, names="cluster").build())
    >>> program.eq_names
    ['point[0]', 'point[1]', 'cluster[0]', 'cluster[1]']
    """

    def __init__(self, variables: Sequence[Hashable]):
        self._variables = list(variables)
        self._objective: dict[str, Any] = {}
        self._blocks = {kind: _Block(kind) for kind in ("eq", "ineq", "implied")}
        self._pairs: list[np.ndarray] = []
        self._pair_names: list[str] = []
        self._space: FeasibleSpace | None = None
        self._hints: dict[str, Any] = {}

    def objective(self, quadratic=None, linear=None, offset: float = 0.0) -> "ProgramBuilder":
        """``zᵀQz + bᵀz + c`` (see :class:`~qvision.BinaryProgram` for the accepted forms)."""
        self._objective = {"quadratic": quadratic, "linear": linear, "offset": offset}
        return self

    def equal(self, matrix, rhs, names=None) -> "ProgramBuilder":
        """Equality rows ``G z = d`` (``rhs`` a scalar or one value per row)."""
        self._blocks["eq"].add(matrix, rhs, names, len(self._variables))
        return self

    def at_most(self, matrix, rhs, names=None) -> "ProgramBuilder":
        """Inequality rows ``A z <= e``."""
        self._blocks["ineq"].add(matrix, rhs, names, len(self._variables))
        return self

    def exclude(self, pairs, names=None) -> "ProgramBuilder":
        """Pairs of variable indices that must not both be 1."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        self._pairs.append(pairs)
        self._pair_names += _row_names(names, len(pairs), "excl", len(self._pair_names))
        return self

    def implied(self, matrix, rhs) -> "ProgramBuilder":
        """Valid inequalities ``C z <= f`` the constraints already imply (MIQP cuts)."""
        self._blocks["implied"].add(matrix, rhs, None, len(self._variables))
        return self

    def enumerable(self, space: FeasibleSpace) -> "ProgramBuilder":
        """The feasible set as data exact solvers enumerate (one of :mod:`qvision.program.spaces`)."""
        self._space = space
        return self

    def hints(self, **hints: Any) -> "ProgramBuilder":
        """What the family knows that helps solvers: ``feasible_point``, ``multiplier_bound``,
        ``row_multipliers``, ``warm_start``, ``energy_resolution`` (see
        :class:`~qvision.BinaryProgram`)."""
        unknown = sorted(set(hints) - set(_HINTS))
        if unknown:
            raise ValidationError("hints", f"name {unknown}", f"use some of {list(_HINTS)}")
        self._hints.update(hints)
        return self

    def build(self) -> BinaryProgram:
        """The program, every part checked (a :class:`~qvision.ValidationError` names the field)."""
        eq, eq_rhs, eq_names = self._blocks["eq"].stacked()
        ineq, ineq_rhs, ineq_names = self._blocks["ineq"].stacked()
        implied, implied_rhs, _ = self._blocks["implied"].stacked()
        pairs = np.vstack(self._pairs) if self._pairs else None
        return BinaryProgram(
            self._variables, **self._objective,
            eq_matrix=eq, eq_rhs=eq_rhs, eq_names=eq_names,
            ineq_matrix=ineq, ineq_rhs=ineq_rhs, ineq_names=ineq_names,
            exclusions=pairs, exclusion_names=self._pair_names if self._pairs else None,
            implied_matrix=implied, implied_rhs=implied_rhs,
            feasible_space=self._space, **self._hints)
