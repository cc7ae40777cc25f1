r"""dimod's models as :class:`~qvision.BinaryProgram`\ s: a BQM (:func:`from_bqm`) and a CQM
of binary variables with linear constraints and exclusions (:func:`from_cqm`).

What a binary program cannot hold is refused in one line that names it: integer or real
variables, quadratic constraints (other than the exclusion ``z_i z_j = 0``), soft
constraints.

>>> import dimod
>>> cqm = dimod.ConstrainedQuadraticModel()
>>> x, y, z = dimod.Binaries("xyz")
>>> cqm.set_objective(x * y - 2 * z)
>>> _ = cqm.add_constraint(x + y + z == 2, label="two")
>>> program = from_cqm(cqm)
>>> program.variables, program.eq_names
(['x', 'y', 'z'], ['two'])
"""

from __future__ import annotations

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.binary_program import BinaryProgram

sp = lazy_module("scipy.sparse")

__all__ = ["from_bqm", "from_cqm", "assembled"]


def from_bqm(bqm) -> BinaryProgram:
    """A :class:`dimod.BinaryQuadraticModel` as an unconstrained program.

    A SPIN model is converted to BINARY (``s = 2x − 1``), so the program's energies equal
    the model's and its samples are the binary ones.

    Parameters
    ----------
    bqm : dimod.BinaryQuadraticModel
        Any labels, BINARY or SPIN, finite biases.

    Examples
    --------
    >>> import dimod
    >>> bqm = dimod.BinaryQuadraticModel({"a": 1.0, "b": -1.0}, {("a", "b"): 2.0}, 0.5, "BINARY")
    >>> program = from_bqm(bqm)
    >>> program.energy([[1, 1]]).tolist(), float(bqm.energy({"a": 1, "b": 1}))
    ([2.5], 2.5)
    """
    import dimod

    if not isinstance(bqm, dimod.BinaryQuadraticModel):
        raise ValidationError("bqm", f"is a {type(bqm).__name__}",
                              "give a dimod.BinaryQuadraticModel (a CQM goes to from_cqm)")
    if bqm.vartype is dimod.SPIN:
        bqm = bqm.change_vartype(dimod.BINARY, inplace=False)
    variables = list(bqm.variables)
    linear, (rows, cols, values), offset = bqm.to_numpy_vectors(variable_order=variables)
    _check_finite("bqm", np.concatenate([linear, values, [offset]]))
    n = len(variables)
    quadratic = sp.csr_matrix((values, (rows, cols)), shape=(n, n))
    return BinaryProgram(variables, quadratic, linear, float(offset))


def _check_finite(field: str, values: np.ndarray) -> None:
    if not np.all(np.isfinite(values)):
        raise ValidationError(field, "has a coefficient that is NaN or infinite",
                              "give finite coefficients")


def _binary_variables(cqm) -> list:
    import dimod

    variables = list(cqm.variables)
    for v in variables:
        vartype = cqm.vartype(v)
        if vartype is dimod.SPIN:
            raise ValidationError("cqm", f"variable {v!r} is SPIN", "change it to BINARY "
                                  "(cqm.change_vartype('BINARY', v)); qvision programs are binary")
        if vartype is not dimod.BINARY:
            raise ValidationError("cqm", f"variable {v!r} is {vartype.name}, not binary",
                                  "qvision solves binary programs; write an integer as binary digits")
    return variables


def _quadratic_model_arrays(model, index: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """``(linear columns, linear values, quadratic (i, j) pairs, quadratic values, offset)``."""
    linear = model.linear
    columns = np.fromiter((index[v] for v in linear), dtype=np.int64, count=len(linear))
    values = np.fromiter(linear.values(), dtype=np.float64, count=len(linear))
    quad = model.quadratic
    pairs = np.array([(index[u], index[v]) for u, v in quad], dtype=np.int64).reshape(-1, 2)
    weights = np.fromiter(quad.values(), dtype=np.float64, count=len(quad))
    return columns, values, pairs, weights, float(model.offset)


def from_cqm(cqm) -> BinaryProgram:
    """A :class:`dimod.ConstrainedQuadraticModel` of binary variables as a program.

    Linear equality rows become ``G z = d``, ``<=`` and ``>=`` rows ``A z <= e`` (a ``>=``
    row negated), and a constraint that is a single product ``a z_i z_j`` with nothing else
    (``== 0`` or ``<= 0``, ``a > 0``) an exclusion. Constraint labels are kept as row names
    (as ``str``). Integer, real or spin variables, other quadratic constraints and soft
    constraints are refused, naming the variable or constraint.

    Parameters
    ----------
    cqm : dimod.ConstrainedQuadraticModel
        Binary variables only.

    Examples
    --------
    >>> import dimod
    >>> x, y, z = dimod.Binaries("xyz")
    >>> cqm = dimod.ConstrainedQuadraticModel()
    >>> cqm.set_objective(x - 2 * y + z)
    >>> _ = cqm.add_constraint(x + y + z == 1, label="one")
    >>> _ = cqm.add_constraint(x + z <= 1, label="cap")
    >>> program = from_cqm(cqm)
    >>> program.eq_names, program.ineq_names, program.objective([[0, 1, 0]]).tolist()
    (['one'], ['cap'], [-2.0])
    """
    import dimod

    if not isinstance(cqm, dimod.ConstrainedQuadraticModel):
        raise ValidationError("cqm", f"is a {type(cqm).__name__}",
                              "give a dimod.ConstrainedQuadraticModel (a BQM goes to from_bqm)")
    variables = _binary_variables(cqm)
    index = {v: k for k, v in enumerate(variables)}
    n = len(variables)
    columns, values, pairs, weights, offset = _quadratic_model_arrays(cqm.objective, index)
    _check_finite("cqm objective", np.concatenate([values, weights, [offset]]))
    linear = np.zeros(n)
    np.add.at(linear, columns, values)
    quadratic = sp.csr_matrix((weights, (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    rows: dict[str, list] = {"eq": [], "ineq": []}  # (columns, values, rhs, name) per row
    exclusions, exclusion_names = [], []
    soft = set(cqm._soft) if cqm.num_soft_constraints else set()  # dimod has no public test
    for label, comparison in cqm.constraints.items():
        if label in soft:
            raise ValidationError("cqm", f"constraint {label!r} is soft",
                                  "make it hard, or move its penalty into the objective")
        lhs = comparison.lhs
        sense = comparison.sense.value  # '==', '<=' or '>='
        rhs = float(comparison.rhs) - float(lhs.offset)
        cols, vals, qpairs, qweights, _ = _quadratic_model_arrays(lhs, index)
        _check_finite(f"cqm constraint {label!r}", np.concatenate([vals, qweights, [rhs]]))
        if len(qpairs):
            if (len(qpairs) == 1 and not np.any(vals) and rhs == 0 and qweights[0] > 0
                    and sense in ("==", "<=")):
                exclusions.append(qpairs[0])
                exclusion_names.append(str(label))
                continue
            raise ValidationError("cqm", f"constraint {label!r} is quadratic",
                                  "qvision takes linear constraints and exclusions z_i z_j = 0 "
                                  "only; linearise it or move it into the objective as a penalty")
        cols, vals = cols[vals != 0], vals[vals != 0]
        if sense == ">=":
            vals, rhs = -vals, -rhs
        rows["eq" if sense == "==" else "ineq"].append((cols, vals, rhs, str(label)))
    return assembled(variables, quadratic, linear, offset, rows, exclusions, exclusion_names)


def assembled(variables: list, quadratic, linear: np.ndarray, offset: float, rows: dict[str, list],
               exclusions: list, exclusion_names: list[str]) -> BinaryProgram:
    """The program of a reader's pieces: ``rows["eq"]`` and ``rows["ineq"]`` hold one
    ``(columns, values, rhs, name)`` per row (``<=`` for inequalities)."""
    n = len(variables)

    def matrix(kind):
        if not rows[kind]:
            return None, None, None
        ids = np.concatenate([np.full(len(c), k) for k, (c, _, _, _) in enumerate(rows[kind])])
        built = sp.csr_matrix((np.concatenate([v for _, v, _, _ in rows[kind]]),
                               (ids, np.concatenate([c for c, _, _, _ in rows[kind]]))),
                              shape=(len(rows[kind]), n))
        return built, np.array([r for _, _, r, _ in rows[kind]]), [name for *_, name in rows[kind]]

    eq, eq_rhs, eq_names = matrix("eq")
    ineq, ineq_rhs, ineq_names = matrix("ineq")
    return BinaryProgram(variables, quadratic, linear, offset, eq_matrix=eq, eq_rhs=eq_rhs,
                         eq_names=eq_names, ineq_matrix=ineq, ineq_rhs=ineq_rhs, ineq_names=ineq_names,
                         exclusions=np.array(exclusions, dtype=np.int64).reshape(-1, 2),
                         exclusion_names=exclusion_names)
