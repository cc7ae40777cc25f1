"""LP and MPS files read by SCIP, as a :class:`~qvision.BinaryProgram`.

SCIP carries a quadratic objective as an auxiliary continuous variable bounded by the
quadratic form ("objective >= x'Qx"); that row is folded back into the objective. What a
binary program cannot hold (integer or continuous variables, quadratic constraints other
than exclusions ``z_i z_j = 0``) is refused in one line naming it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError
from qvision.lazy import lazy_module
from qvision.program.binary_program import BinaryProgram
from qvision.program.dimod_models import assembled

sp = lazy_module("scipy.sparse")

__all__ = ["read_with_scip"]

_NOT_BINARY = "qvision solves binary programs"
# SCIP's handlers of quadratic constraints (the objective's epigraph row, exclusions).
QUADRATIC_KINDS = ("quadratic", "nonlinear")


def read_with_scip(path: Path) -> BinaryProgram:
    """The program of an LP or MPS file, read by SCIP."""
    try:
        from pyscipopt import Model
    except ImportError:
        raise MissingDependencyError("reading MPS files", "pyscipopt", "") from None
    model = Model()
    model.hideOutput()
    try:
        model.readProblem(str(path))
    except Exception as error:  # SCIP raises a bare Exception on a parse error, OSError on I/O
        raise ValidationError("model file", f"SCIP cannot read {path} ({error})",
                              "check that it is a valid LP or MPS file") from None
    return _Reading(model, path).program()


class _Reading:
    """One file's model, taken apart into the pieces of a program."""

    def __init__(self, model, path: Path):
        self.model, self.path = model, path
        binary, self.epigraph = [], {}
        for var in model.getVars():
            kind = var.vtype()
            if kind == "BINARY" or (kind in ("INTEGER", "IMPLINT") and var.getLbOriginal() >= 0
                                    and var.getUbOriginal() <= 1):
                binary.append(var)
            elif kind == "CONTINUOUS":
                self.epigraph[var.name] = var
            else:
                raise ValidationError("model file", f"variable {var.name!r} of {path} is {kind.lower()}",
                                      _NOT_BINARY)
        self.variables = [v.name for v in binary]
        self.index = {name: k for k, name in enumerate(self.variables)}
        sign = -1.0 if model.getObjectiveSense() == "maximize" else 1.0
        self.linear, self.offset = np.zeros(len(self.variables)), sign * float(model.getObjoffset())
        self.objective_of = {}  # epigraph variable -> its coefficient in the objective
        for term, coefficient in model.getObjective().terms.items():
            name = term.vartuple[0].name
            if name in self.index:
                self.linear[self.index[name]] += sign * coefficient
            elif coefficient:
                self.objective_of[name] = sign * coefficient
        self.quadratic: list[tuple[int, int, float]] = []
        self.rows: dict[str, list] = {"eq": [], "ineq": []}
        self.exclusions, self.exclusion_names = [], []

    def program(self) -> BinaryProgram:
        for cons in self.model.getConss():
            self._take(cons)
        if self.epigraph:
            raise ValidationError("model file", f"variable {next(iter(self.epigraph))!r} of "
                                  f"{self.path} is continuous", _NOT_BINARY)
        n = len(self.variables)
        rows, cols, vals = (list(column) for column in zip(*self.quadratic)) if self.quadratic else ([], [], [])
        quadratic = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
        return assembled(self.variables, quadratic, self.linear, self.offset, self.rows,
                         self.exclusions, self.exclusion_names)

    def _terms(self, cons):
        """``(lhs, rhs, linear terms, bilinear terms, square terms)`` of a constraint."""
        model, infinity = self.model, self.model.infinity()
        lhs, rhs = model.getLhs(cons), model.getRhs(cons)
        lhs, rhs = (-math.inf if lhs <= -infinity else lhs), (math.inf if rhs >= infinity else rhs)
        if cons.isLinear():
            return lhs, rhs, dict(model.getValsLinear(cons)), [], []
        # (u, v, coefficient), (var, square coefficient, linear coefficient), (var, c)
        bilinear, squares, lin = model.getTermsQuadratic(cons)
        terms = {var.name: value for var, value in lin}
        squares = [term for term in squares if term[1] or term[2]]  # SCIP lists every product's variables
        merged: dict = {}  # MPS's QCMATRIX holds each product twice, as halves
        for u, v, c in bilinear:
            key = tuple(sorted((u.name, v.name)))
            merged[key] = (u, v, merged.get(key, (u, v, 0.0))[2] + c)
        return lhs, rhs, terms, list(merged.values()), squares

    def _take(self, cons) -> None:
        kind = cons.getConshdlrName()
        if not (cons.isLinear() or kind in QUADRATIC_KINDS):  # SOS, indicator, and the like
            raise ValidationError("model file", f"constraint {cons.name!r} of {self.path} is a {kind} "
                                  "constraint, which a binary program cannot hold",
                                  "write it as linear rows over binary variables")
        lhs, rhs, terms, bilinear, squares = self._terms(cons)
        aux = [name for name in terms if name in self.epigraph]
        if aux:  # SCIP's "objective >= quadratic form" row
            self._fold_into_objective(cons, aux, lhs, rhs, terms, bilinear, squares)
        elif bilinear or squares:
            if len(bilinear) == 1 and not squares and not any(terms.values()) and rhs == 0 and bilinear[0][2] > 0:
                u, v, _ = bilinear[0]
                self.exclusions.append((self.index[u.name], self.index[v.name]))
                self.exclusion_names.append(cons.name)
                return
            raise ValidationError("model file", f"constraint {cons.name!r} of {self.path} is quadratic",
                                  "qvision takes linear constraints and exclusions z_i z_j = 0 only")
        else:
            self._add_linear_row(cons.name, lhs, rhs, terms)

    def _fold_into_objective(self, cons, aux, lhs, rhs, terms, bilinear, squares) -> None:
        name = aux[0]
        a = terms.pop(name)
        weight = self.objective_of.get(name, 0.0)
        bound = rhs if weight * a < 0 else lhs  # the side that binds at the optimum
        if len(aux) > 1 or not math.isfinite(bound):
            raise ValidationError("model file", f"constraint {cons.name!r} of {self.path} ties a "
                                  "continuous variable to the model in a way qvision cannot fold "
                                  "into the objective", _NOT_BINARY)
        scale = -weight / a  # objective += scale · (expression − bound)
        index, linear = self.index, self.linear
        self.quadratic += [(index[u.name], index[v.name], scale * c) for u, v, c in bilinear]
        for var, c, lin_c in squares:
            linear[index[var.name]] += scale * (c + lin_c)
        for var_name, c in terms.items():
            linear[index[var_name]] += scale * c
        self.offset -= scale * bound
        self.epigraph.pop(name)

    def _add_linear_row(self, name: str, lhs: float, rhs: float, terms: dict) -> None:
        cols = np.array([self.index[var] for var in terms], dtype=np.int64)
        vals = np.array(list(terms.values()), dtype=np.float64)
        if math.isfinite(lhs) and math.isfinite(rhs) and lhs == rhs:
            self.rows["eq"].append((cols, vals, rhs, name))
            return
        if math.isfinite(rhs):
            self.rows["ineq"].append((cols, vals, rhs, name if not math.isfinite(lhs) else f"{name}_le"))
        if math.isfinite(lhs):
            self.rows["ineq"].append((cols, -vals, -lhs, name if not math.isfinite(rhs) else f"{name}_ge"))
