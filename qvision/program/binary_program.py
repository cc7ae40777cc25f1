"""The one intermediate form: a binary program with a sparse quadratic objective.

A :class:`BinaryProgram` is what every problem compiles to and what every solver reads.
Its objective is ``zᵀQz + bᵀz + c`` over binary ``z``; its constraints are named equality
rows ``Gz = d``, inequality rows ``Az <= e`` and pairwise exclusions ``z_i z_j = 0``.
Samplers see it through :meth:`BinaryProgram.to_bqm`, with the quadratic penalty of
DESIGN.md::

    energy(z) = objective(z) + Σ_i λ_i (G_i z − d_i)² + Σ_e λ_e z_i z_j

Everything that takes samples takes a matrix of them (one sample per row) and is one
sparse matrix product, never a Python loop over samples or variables.

This module holds the data and its checks; the methods come from one module per job:
:mod:`qvision.program.evaluation` (objective, violations, feasibility), :mod:`qvision.program.penalties`
(penalty, energy, provable and first-order multipliers) and :mod:`qvision.program.conversions`
(BQM, CQM). Families assemble programs with :class:`qvision.program.builder.ProgramBuilder`; the
keyword constructor is the plain data form that readers of stored programs use.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.conversions import ProgramConversions
from qvision.program.evaluation import ProgramEvaluation, columns_of
from qvision.program.penalties import Multipliers, ProgramPenalties
from qvision.program.spaces import FeasibleSpace

sp = lazy_module("scipy.sparse")

__all__ = ["BinaryProgram", "Multipliers", "columns_of"]


def _as_csr(matrix, shape: tuple[int, int], field: str) -> sp.csr_matrix:
    if matrix is None:
        return sp.csr_matrix(shape, dtype=np.float64)
    out = sp.csr_matrix(matrix, dtype=np.float64)
    if out.shape != shape:
        raise ValidationError(field, f"has shape {out.shape}, expected {shape}",
                              "give one column per variable")
    if out.nnz and not np.all(np.isfinite(out.data)):
        raise ValidationError(field, "contains NaN or infinite entries", "use finite numbers")
    return out


def _strictly_upper(matrix: sp.csr_matrix) -> bool:
    """Whether every stored entry of a CSR matrix lies above its diagonal (each non-empty
    row's smallest column against the row: no temporary the size of the entries)."""
    rows = np.flatnonzero(np.diff(matrix.indptr))
    if not len(rows):
        return True
    smallest = np.minimum.reduceat(matrix.indices, matrix.indptr[rows])  # rows between are empty
    return bool((smallest > rows).all())


def _as_vector(values, length: int, field: str) -> np.ndarray:
    if values is None:
        return np.zeros(length)
    out = np.asarray(values, dtype=np.float64).reshape(-1)
    if out.shape != (length,):
        raise ValidationError(field, f"has {out.size} entries, expected {length}",
                              "give one entry per variable or row")
    if not np.all(np.isfinite(out)):
        raise ValidationError(field, "contains NaN or infinite entries", "use finite numbers")
    return out


def _binary_vector(values, length: int, field: str) -> np.ndarray | None:
    """``values`` as a checked 0/1 vector of ``length``, or ``None`` when none is given."""
    if values is None:
        return None
    vector = _as_vector(values, length, field)
    if not np.isin(vector, (0.0, 1.0)).all():
        raise ValidationError(field, "holds a value other than 0 and 1", "give a binary assignment")
    return vector


def _names(names, count: int, prefix: str, field: str) -> list[str]:
    if names is None:
        return [f"{prefix}{i}" for i in range(count)]
    names = [str(n) for n in names]
    if len(names) != count:
        raise ValidationError(field, f"has {len(names)} names for {count} rows",
                              "give exactly one name per row")
    return names


def _objective(quadratic, linear, offset, n: int):
    """``(couplings, linear, offset)``: ``Q`` folded into strictly upper-triangular couplings
    (``z_i z_j``, i < j, gets ``Q_ij + Q_ji``) and its diagonal into the linear terms."""
    q = _as_csr(quadratic, (n, n), "quadratic")
    diagonal = q.diagonal()
    # A Q that is strictly upper triangular already (what families build) is kept as it
    # is: Q + Qᵀ and its triangle would copy a large program twice over.
    if _strictly_upper(q):  # shares the caller's arrays unless they need tidying
        tidy = q.has_canonical_format and not (q.data == 0).any()
        couplings = q if tidy else q.copy()
        couplings.sum_duplicates()
    else:
        couplings = sp.triu(q + q.T, k=1, format="csr")
    couplings.eliminate_zeros()
    linear = _as_vector(linear, n, "linear") + diagonal
    offset = float(offset)
    if not np.isfinite(offset):
        raise ValidationError("offset", "is not finite", "use a finite number")
    return couplings, linear, offset


def _rows(matrix, rhs, names, n: int, kind: str):
    """``(matrix, rhs, names)`` of one kind of constraint rows, checked."""
    count = 0 if matrix is None else sp.csr_matrix(matrix).shape[0]
    return (_as_csr(matrix, (count, n), f"{kind}_matrix"), _as_vector(rhs, count, f"{kind}_rhs"),
            _names(names, count, kind, f"{kind}_names"))


class BinaryProgram(ProgramConversions, ProgramPenalties, ProgramEvaluation):
    """A binary quadratic program with named linear constraints.

    Parameters
    ----------
    variables : sequence of hashable
        One label per binary variable, in column order.
    quadratic : sparse or dense (n, n) array, optional
        ``Q`` of ``zᵀQz``. Any orientation is accepted: the program folds it into a
        strictly upper-triangular coupling matrix plus the diagonal, which for binary
        variables is linear (``z_i² = z_i``).
    linear : (n,) array, optional
        ``b``.
    offset : float, optional
        ``c``.
    eq_matrix, eq_rhs : (r, n) array and (r,) array, optional
        Equality rows ``G z = d``.
    eq_names : sequence of str, optional
        One name per equality row (defaults to ``eq0, eq1, ...``).
    ineq_matrix, ineq_rhs, ineq_names : optional
        Inequality rows ``A z <= e``.
    exclusions : (q, 2) integer array, optional
        Pairs of variable indices that must not both be 1 (``z_i z_j = 0``).
    exclusion_names : sequence of str, optional
    feasible_space : FeasibleSpace, optional
        Enumerable feasible set, for exact solvers (one of :mod:`qvision.program.spaces`, or any
        object of that protocol; it should hold data only, so the program pickles).
    feasible_point : (n,) 0/1 array, optional
        Any one feasible assignment. It tightens the default penalty multiplier (see
        :meth:`default_multiplier`) and starts the multiplier escalation.
    multiplier_bound : float, optional
        A problem-specific proof: a multiplier above which the feasible optimum is the
        ground state. :meth:`default_multiplier` takes the smaller of it and the generic
        bound.
    row_multipliers : (rows,) array, optional
        A problem-specific proof per penalty row: one multiplier per row of
        :attr:`penalty_rows` under which the feasible optimum is the ground state. The
        provable multipliers (:meth:`provable_multipliers`) take the smaller of it and
        :meth:`default_multiplier`, row by row.

    implied_matrix, implied_rhs : (s, n) array and (s,) array, optional
        Valid inequalities ``C z <= f`` that the constraints already imply (for example one
        clique row ``Σ z <= 1`` standing for many exclusions). They change no feasible set:
        MIQP solvers add them to tighten their relaxation; samplers, penalties and
        feasibility checks ignore them.
    warm_start : (n,) 0/1 array, optional
        A good assignment found by other means (a classical tracker, an earlier window).
        MIQP solvers hand it over as a MIP start, so their incumbent is never worse than it
        when it is feasible; it changes nothing else.
    energy_resolution : float, optional
        The smallest objective difference between answers that the problem wants told
        apart. Annealers end their default schedule where it is accepted 1 % of the time
        (see :func:`qvision.plugins_api.annealing.logical_beta_range`); without it they read a scale off
        the couplings and biases.

    Notes
    -----
    Every argument is data: a compiled program holds no callback into the problem that
    made it, so it pickles, and it solves in a process that never imported that family.
    Families assemble it with :class:`~qvision.ProgramBuilder`.

    Examples
    --------
    >>> program = BinaryProgram(["a", "b", "c"], [[0, 2, 0], [0, 0, 0], [0, 0, 0]], [1.0, -1.0, 0.5],
    ...                         eq_matrix=[[1, 1, 1]], eq_rhs=[1], exclusions=[[0, 2]])
    >>> program
    BinaryProgram(3 variables, 1 couplings, 1 equality rows, 0 inequality rows, 1 exclusions)
    >>> z = [[0, 1, 0], [1, 1, 0]]
    >>> program.objective(z).tolist(), program.is_feasible(z).tolist()
    ([-1.0, 2.0], [True, False])
    >>> program.energy(z, multipliers=5.0).tolist()  # a violation of 1, squared, times 5
    [-1.0, 7.0]
    """

    def __init__(
        self,
        variables: Sequence[Hashable],
        quadratic=None,
        linear=None,
        offset: float = 0.0,
        *,
        eq_matrix=None,
        eq_rhs=None,
        eq_names: Sequence[str] | None = None,
        ineq_matrix=None,
        ineq_rhs=None,
        ineq_names: Sequence[str] | None = None,
        exclusions=None,
        exclusion_names: Sequence[str] | None = None,
        feasible_space: FeasibleSpace | None = None,
        feasible_point=None,
        multiplier_bound: float | None = None,
        row_multipliers=None,
        implied_matrix=None,
        implied_rhs=None,
        warm_start=None,
        energy_resolution: float | None = None,
    ):
        self.variables = list(variables)
        n = len(self.variables)
        if len(set(self.variables)) != n:
            raise ValidationError("variables", "contains repeated labels",
                                  "give every variable a distinct label")

        self.couplings, self.linear, self.offset = _objective(quadratic, linear, offset, n)
        self.eq_matrix, self.eq_rhs, self.eq_names = _rows(eq_matrix, eq_rhs, eq_names, n, "eq")
        self.ineq_matrix, self.ineq_rhs, self.ineq_names = _rows(ineq_matrix, ineq_rhs, ineq_names, n, "ineq")
        pairs = np.zeros((0, 2), dtype=np.int64) if exclusions is None else np.asarray(exclusions)
        pairs = pairs.astype(np.int64).reshape(-1, 2)
        if pairs.size and (pairs.min() < 0 or pairs.max() >= n or np.any(pairs[:, 0] == pairs[:, 1])):
            raise ValidationError("exclusions", "holds a pair outside 0..n-1 or a variable paired "
                                  "with itself", "give pairs of two distinct variable indices")
        self.exclusions = np.sort(pairs, axis=1)
        self.exclusion_names = _names(exclusion_names, len(pairs), "excl", "exclusion_names")

        self.implied_matrix, self.implied_rhs, _ = _rows(implied_matrix, implied_rhs, None, n, "implied")
        self.warm_start = _binary_vector(warm_start, n, "warm_start")
        if energy_resolution is not None and not (np.isfinite(energy_resolution) and energy_resolution > 0):
            raise ValidationError("energy_resolution", f"is {energy_resolution!r}", "use a positive number")
        self.energy_resolution = None if energy_resolution is None else float(energy_resolution)

        names = self.eq_names + self.ineq_names + self.exclusion_names
        if len(set(names)) != len(names):
            raise ValidationError("constraint names", "are not unique",
                                  "give every constraint row a distinct name")

        self.feasible_space = feasible_space
        self.feasible_point = _binary_vector(feasible_point, n, "feasible_point")
        self.multiplier_bound = None
        if multiplier_bound is not None:
            self.multiplier_bound = float(multiplier_bound)
            if not (np.isfinite(self.multiplier_bound) and self.multiplier_bound >= 0):
                raise ValidationError("multiplier_bound", f"is {multiplier_bound!r}",
                                      "give a finite non-negative multiplier")
        self.row_multipliers = None
        if row_multipliers is not None:
            rows = np.asarray(row_multipliers, dtype=np.float64).reshape(-1)
            count = len(self.penalty_rows)
            if rows.shape != (count,) or not np.all(np.isfinite(rows)) or np.any(rows < 0):
                raise ValidationError("row_multipliers", f"has {rows.size} values for {count} penalty "
                                      "rows, or a negative or non-finite one",
                                      "give one non-negative multiplier per penalty row")
            self.row_multipliers = rows
        self._eq_matrix_t = self.eq_matrix.T.tocsr()

    # ------------------------------------------------------------------ sizes and names
    @property
    def penalty_rows(self) -> list[str]:
        """Names of the rows that carry a multiplier: equality rows, then exclusions."""
        return self.eq_names + self.exclusion_names

    @property
    def constraint_names(self) -> list[str]:
        """Names of every constraint row, in the column order of :meth:`violations`."""
        return self.eq_names + self.ineq_names + self.exclusion_names

    def __repr__(self) -> str:
        return (f"BinaryProgram({self.num_variables} variables, {self.couplings.nnz} couplings, "
                f"{len(self.eq_names)} equality rows, {len(self.ineq_names)} inequality rows, "
                f"{len(self.exclusion_names)} exclusions)")
