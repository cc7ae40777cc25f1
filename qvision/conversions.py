"""A :class:`~qvision.BinaryProgram` as dimod models: the penalised BQM that samplers
take, the objective alone, and the constrained CQM (no penalties).

Files (LP, MPS, CQM, BQM) are :mod:`qvision.interchange`'s job; it reads and writes
through these.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import ValidationError
from .penalties import Multipliers
from .sparse import row_entries

if TYPE_CHECKING:
    import dimod

__all__ = ["ProgramConversions"]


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
        quad, linear, offset = self.penalised_form(multipliers)
        quad = quad.tocoo()
        return dimod.BinaryQuadraticModel.from_numpy_vectors(
            linear, (quad.row, quad.col, quad.data), offset, dimod.BINARY,
            variable_order=self.variables)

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
