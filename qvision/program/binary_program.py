"""The one intermediate form: a binary program with a sparse quadratic objective.

A :class:`BinaryProgram` is what every problem compiles to and what every solver reads.
Its objective is ``zᵀQz + bᵀz + c`` over binary ``z``; its constraints are named equality
rows ``Gz = d``, inequality rows ``Az <= e`` and pairwise exclusions ``z_i z_j = 0``.
Samplers see it through :meth:`BinaryProgram.to_bqm`, with the quadratic penalty of
DESIGN.md::

    energy(z) = objective(z) + Σ_i λ_i (G_i z − d_i)² + Σ_e λ_e z_i z_j

Everything that takes samples takes a matrix of them (one sample per row) and is one
sparse matrix product, never a Python loop over samples or variables.

This module holds the one class: its data and checks, what it says of samples, and its
penalties; the provable and first-order multipliers, the penalised form and the dimod views
are implemented in :mod:`qvision.program.penalties`, which its methods call. Families assemble
programs with :class:`qvision.program.builder.ProgramBuilder`; the keyword constructor is the
plain data form that readers of stored programs use.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import TYPE_CHECKING, Union

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program import penalties
from qvision.program.spaces import FeasibleSpace

if TYPE_CHECKING:
    import dimod

sp = lazy_module("scipy.sparse")

__all__ = ["BinaryProgram", "Multipliers", "columns_of"]

Multipliers = Union[float, Sequence[float], np.ndarray, Mapping[str, float], None]


def columns_of(variables: Sequence[Hashable], labels: Sequence[Hashable], field: str) -> np.ndarray:
    """Where each of ``variables`` sits among ``labels`` (columns of samples so labelled);
    a variable missing from ``labels`` is a :class:`ValidationError` naming ``field``."""
    position = {v: k for k, v in enumerate(labels)}
    try:
        return np.fromiter((position[v] for v in variables), dtype=np.int64, count=len(variables))
    except KeyError as missing:
        raise ValidationError(field, f"lack variable {missing.args[0]!r}",
                              "give a value for every variable of the program") from None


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


class BinaryProgram:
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

    # ------------------------------------------------------------------ samples
    @property
    def num_variables(self) -> int:
        return len(self.variables)

    def as_samples(self, samples) -> np.ndarray:
        """Check and convert samples to a ``(m, n)`` float matrix of zeros and ones."""
        z = np.asarray(samples, dtype=np.float64)
        if z.ndim == 1:
            z = z[None, :]
        if z.ndim != 2 or z.shape[1] != self.num_variables:
            raise ValidationError("samples", f"have shape {np.shape(samples)}, expected "
                                  f"(m, {self.num_variables})", "give one column per variable")
        if not np.all((z == 0) | (z == 1)):
            raise ValidationError("samples", "contain values other than 0 and 1",
                                  "pass binary samples (spin samples: (s + 1) / 2)")
        return z

    def objective(self, samples, *, validate: bool = True) -> np.ndarray:
        """``zᵀQz + bᵀz + c`` for every row of ``samples``.

        ``validate=False`` skips the shape and 0/1 checks, for callers (exact enumeration)
        whose states are binary by construction.
        """
        z = self.as_samples(samples) if validate else np.asarray(samples, dtype=np.float64)
        return np.einsum("ij,ij->i", z @ self.couplings, z) + z @ self.linear + self.offset

    def marginal_objective(self, z: np.ndarray) -> np.ndarray:
        """``m_k``: the objective change of switching variable ``k`` on, given the rest of ``z``."""
        z = np.asarray(z, dtype=np.float64)
        return self.couplings @ z + self.couplings.T @ z + self.linear

    def objective_bounds(self) -> tuple[float, float]:
        """Cheap lower and upper bounds of the objective over all ``2**n`` states."""
        c = self.couplings.data
        b = self.linear
        low = self.offset + b[b < 0].sum() + c[c < 0].sum()
        high = self.offset + b[b > 0].sum() + c[c > 0].sum()
        return float(low), float(high)

    def residuals(self, samples) -> np.ndarray:
        """``G z − d`` for every sample, shape ``(m, r)``."""
        z = self.as_samples(samples)
        return z @ self._eq_matrix_t - self.eq_rhs

    def exclusion_products(self, samples) -> np.ndarray:
        """``z_i z_j`` of every exclusion pair for every sample, shape ``(m, q)``."""
        z = self.as_samples(samples)
        return z[:, self.exclusions[:, 0]] * z[:, self.exclusions[:, 1]]

    def exclusion_matrix(self) -> sp.csr_matrix:
        """Exclusions as linear rows ``z_i + z_j <= 1`` (equivalent on binaries), ``(q, n)``."""
        q = len(self.exclusions)
        return sp.csr_matrix((np.ones(2 * q), (np.repeat(np.arange(q), 2), self.exclusions.ravel())),
                             shape=(q, self.num_variables))

    def exclusions_outside_implied(self) -> np.ndarray:
        """Indices of the exclusions that no implied clique row (0/1 coefficients, right-hand
        side 1) already contains: a MIQP model that has the implied rows needs only these."""
        c = self.implied_matrix
        clique = (self.implied_rhs == 1) & (np.diff(c.indptr) == np.asarray((c == 1).sum(axis=1)).ravel())
        if not len(self.exclusions) or not clique.any():
            return np.arange(len(self.exclusions))
        rows = c[clique]
        together = (rows.T @ rows).tocsr()  # (n, n): how many clique rows hold both variables
        i, j = self.exclusions[:, 0], self.exclusions[:, 1]
        return np.flatnonzero(np.asarray(together[i, j]).ravel() == 0)

    def violations(self, samples) -> np.ndarray:
        """Amount by which each sample violates each row, shape ``(m, rows)``.

        Columns follow :attr:`constraint_names`: ``|G z − d|`` for equality rows,
        ``max(0, A z − e)`` for inequality rows and ``z_i z_j`` for exclusions.
        """
        z = self.as_samples(samples)
        ineq = np.maximum(0.0, z @ self.ineq_matrix.T - self.ineq_rhs)
        return np.hstack([np.abs(self.residuals(z)), ineq, self.exclusion_products(z)])

    def is_feasible(self, samples, atol: float = 1e-9) -> np.ndarray:
        """Boolean mask of the samples that satisfy every constraint row."""
        return np.all(self.violations(samples) <= atol, axis=1)

    def reorder(self, samples, labels: Sequence[Hashable]) -> np.ndarray:
        """Columns of ``samples`` (labelled by ``labels``) rearranged into program order.

        Labels that are not program variables (slack or auxiliary variables a sampler
        added) are dropped; a program variable missing from ``labels`` is an error.
        """
        return np.asarray(samples)[:, columns_of(self.variables, labels, "samples")]

    # ------------------------------------------------------------------ penalties
    def multiplier_vector(self, multipliers: Multipliers = None) -> np.ndarray:
        """One multiplier per penalty row (see :attr:`penalty_rows`).

        ``multipliers`` may be a scalar (the same for every row), a sequence with one value
        per penalty row, or a mapping from row name to value. ``None`` takes
        :meth:`provable_multipliers`.
        """
        count = len(self.penalty_rows)
        if multipliers is None:
            return self.provable_multipliers()
        if isinstance(multipliers, Mapping):
            unknown = set(multipliers) - set(self.penalty_rows)
            missing = [n for n in self.penalty_rows if n not in multipliers]
            if unknown or missing:
                raise ValidationError(
                    "multipliers", f"mapping names unknown rows {sorted(unknown)[:5]} or "
                    f"misses rows {missing[:5]}", "give one value for every penalty row")
            values = np.array([multipliers[n] for n in self.penalty_rows], dtype=np.float64)
        else:
            values = np.asarray(multipliers, dtype=np.float64).reshape(-1)
            if values.size == 1:
                values = np.full(count, float(values[0]))
            elif values.size != count:
                raise ValidationError("multipliers", f"has {values.size} values for {count} "
                                      "penalty rows", "give a scalar or one value per row")
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ValidationError("multipliers", "must be finite and non-negative",
                                  "a penalty multiplier below zero rewards violations")
        return values

    def penalty(self, samples, multipliers: Multipliers = None) -> np.ndarray:
        """``Σ_i λ_i (G_i z − d_i)² + Σ_e λ_e z_i z_j`` for every sample."""
        z = self.as_samples(samples)
        lam = self.multiplier_vector(multipliers)
        r = len(self.eq_names)
        return self.residuals(z)**2 @ lam[:r] + self.exclusion_products(z) @ lam[r:]

    def energy(self, samples, multipliers: Multipliers = None) -> np.ndarray:
        """Penalised energy, exactly what :meth:`to_bqm` assigns to each sample."""
        return self.objective(samples) + self.penalty(samples, multipliers)

    @property
    def has_row_multipliers(self) -> bool:
        """Whether the problem proves multipliers row by row (``row_multipliers``)."""
        return self.row_multipliers is not None

    def provable_multipliers(self) -> np.ndarray:
        """One multiplier per penalty row under which the feasible optimum is the ground
        state: :meth:`default_multiplier`, lowered row by row where the problem proves a
        smaller one (``row_multipliers``)."""
        lam = np.full(len(self.penalty_rows), self.default_multiplier())
        if self.row_multipliers is not None:
            lam = np.minimum(lam, self.row_multipliers)
        return lam

    def default_multiplier(self) -> float:
        """A multiplier that provably makes the feasible optimum the ground state: above the
        gap between a feasible point's objective (or the objective's upper bound) and a
        lower bound, or the problem's own tighter ``multiplier_bound``; the proof is
        :func:`qvision.program.penalties.default_multiplier`'s.

        Raises
        ------
        ValidationError
            If a row has non-integer coefficients, where the argument does not hold.
        """
        return penalties.default_multiplier(self)

    def first_order_multipliers(self, z: np.ndarray, epsilon: float = 0.01) -> np.ndarray:
        """Per penalty row, multipliers under which no single flip away from the feasible
        ``z`` lowers the energy (thesis 7.3.5, eq. 6.14; see
        :func:`qvision.program.penalties.first_order_multipliers`)."""
        return penalties.first_order_multipliers(self, z, epsilon)

    def penalised_form(self, multipliers: Multipliers = None
                       ) -> tuple[sp.csr_matrix, np.ndarray, float]:
        """``(couplings, linear, offset)`` of :meth:`energy` as one quadratic form.

        ``couplings`` is strictly upper triangular; this is the matrix form of
        :meth:`to_bqm`, for code that evaluates energies without building a BQM.
        Inequality rows carry no penalty (as in :meth:`energy`).
        """
        return penalties.penalised_form(self, multipliers)

    def penalised_blocks(self, multipliers: Multipliers = None, entries: int | None = None):
        """:meth:`penalised_form` a block of rows at a time: ``(blocks, linear, offset)``,
        ``blocks`` yielding ``(first_row, couplings of the rows from there)`` and ``linear()``
        complete once they are all read. Each block holds about ``entries`` couplings, so a
        consumer that streams them (:meth:`to_bqm`) never holds ``Gᵀ Λ G`` whole: at 2000
        k-means points its full product would be 16M entries beside an 8M-coupling BQM."""
        return penalties.penalised_blocks(self, multipliers, entries)

    def to_bqm(self, multipliers: Multipliers = None) -> "dimod.BinaryQuadraticModel":
        """The penalised program as a :class:`dimod.BinaryQuadraticModel`.

        Its energy is :meth:`energy`. The objective's couplings and the constraint matrix
        are compiled once; each call only forms ``Gᵀ diag(λ) G`` and adds it, so a loop
        over multipliers (Lagrangian tuning) costs a few sparse products per step.
        """
        return penalties.to_bqm(self, multipliers)

    def objective_bqm(self) -> "dimod.BinaryQuadraticModel":
        """The objective alone (no penalty) as a :class:`dimod.BinaryQuadraticModel`."""
        return penalties.objective_bqm(self)

    def to_cqm(self) -> "dimod.ConstrainedQuadraticModel":
        """The program as a :class:`dimod.ConstrainedQuadraticModel` (no penalties)."""
        return penalties.to_cqm(self)
