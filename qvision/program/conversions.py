"""A :class:`~qvision.BinaryProgram` as dimod models: the penalised BQM that samplers
take, the objective alone, and the constrained CQM (no penalties).

Files (LP, MPS, CQM, BQM) are :mod:`qvision.program.formats`'s job; it reads and writes
through these.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from qvision.errors import ValidationError
from qvision.program.penalties import Multipliers
from qvision.program.sparse import row_entries

if TYPE_CHECKING:
    import dimod

__all__ = ["ProgramConversions"]

BQM_COLUMN_TILE = 256  # variables per column tile when couplings are handed to dimod


class ProgramConversions:
    """dimod views of a program (mixed into :class:`~qvision.BinaryProgram`)."""

    def to_bqm(self, multipliers: Multipliers = None) -> "dimod.BinaryQuadraticModel":
        """The penalised program as a :class:`dimod.BinaryQuadraticModel`.

        Its energy is :meth:`energy`. The objective's couplings and the constraint matrix
        are compiled once; each call only forms ``Gᵀ diag(λ) G`` and adds it, so a loop
        over multipliers (Lagrangian tuning) costs a few sparse products per step.
        """
        import dimod

        if len(self.ineq_names):
            raise ValidationError(
                "ineq_matrix", f"has {len(self.ineq_names)} inequality rows, which a BQM "
                "cannot hold without slack variables",
                "solve the program with a solver that consumes 'program' (see `qvision solvers`), "
                "or use to_cqm()")
        blocks, linear, offset = self.penalised_blocks(multipliers)
        none = np.zeros(0, dtype=np.int32)
        bqm = dimod.BinaryQuadraticModel.from_numpy_vectors(
            np.zeros(self.num_variables), (none, none, np.zeros(0)), offset, dimod.BINARY)
        # The couplings go in a block of rows at a time, in the arrays dimod stores (int32
        # indices, float64 biases), so the BQM's own memory is most of what this costs at any
        # size. Within a block they go a tile of columns at a time: each variable's neighbours
        # still arrive in increasing order (dimod appends, never inserts), and the adjacency
        # lists being appended to stay few enough to sit in cache (2-3x faster at 32M
        # couplings than row by row). dimod adds arrays by index only on index-labelled
        # models: the labels come last.
        for first, block in blocks:
            rows = np.repeat(np.arange(first, first + block.shape[0], dtype=np.int32), np.diff(block.indptr))
            columns = block.indices.astype(np.int32, copy=False)
            tiled = np.argsort(columns // BQM_COLUMN_TILE, kind="stable")
            bqm.data.add_quadratic_from_arrays(rows[tiled], columns[tiled], block.data[tiled])
        bqm.data.add_linear_from_array(linear())
        if self.variables != list(range(self.num_variables)):
            bqm.relabel_variables(dict(enumerate(self.variables)), inplace=True)
        return bqm

    def objective_bqm(self) -> "dimod.BinaryQuadraticModel":
        """The objective alone (no penalty) as a :class:`dimod.BinaryQuadraticModel`."""
        import dimod

        quad = self.couplings.tocoo()
        return dimod.BinaryQuadraticModel.from_numpy_vectors(
            self.linear, (quad.row, quad.col, quad.data), self.offset, dimod.BINARY,
            variable_order=self.variables)

    def to_cqm(self) -> "dimod.ConstrainedQuadraticModel":
        """The program as a :class:`dimod.ConstrainedQuadraticModel` (no penalties)."""
        import dimod

        cqm = dimod.ConstrainedQuadraticModel()
        cqm.set_objective(self.objective_bqm())
        for matrix, rhs, names, sense in ((self.eq_matrix, self.eq_rhs, self.eq_names, "=="),
                                          (self.ineq_matrix, self.ineq_rhs, self.ineq_names, "<=")):
            for row, name in enumerate(names):
                terms = [(self.variables[j], float(a)) for j, a in zip(*row_entries(matrix, row))]
                cqm.add_constraint_from_iterable(terms, sense, rhs=float(rhs[row]), label=name)
        for (i, j), name in zip(self.exclusions, self.exclusion_names):
            cqm.add_constraint_from_iterable(
                [(self.variables[i], self.variables[j], 1.0)], "==", rhs=0.0, label=name)
        return cqm
