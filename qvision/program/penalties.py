"""The penalties of a :class:`~qvision.BinaryProgram` and its dimod views: the bounds that make
the feasible optimum the ground state, the penalised quadratic form, the BQM samplers take,
and the constrained CQM.

With one multiplier ``λ`` per penalty row (DESIGN.md)::

    energy(z) = objective(z) + Σ_i λ_i (G_i z − d_i)² + Σ_e λ_e z_i z_j

The program's methods of the same names call these, their one implementation;
:mod:`qvision.solving.multipliers` escalates from the first-order estimate to the provable
bound. Files (LP, MPS, CQM, BQM) are :mod:`qvision.program.formats`'s job.

>>> from qvision import BinaryProgram
>>> program = BinaryProgram(["a", "b"], linear=[-1, -1], eq_matrix=[[1, 1]], eq_rhs=[1])
>>> program.energy([[1, 1]], multipliers=3.0).tolist()  # objective -2, violation 1, λ 3
[1.0]
>>> float(program.to_bqm(3.0).energy({"a": 1, "b": 1}))
1.0
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.sparse import row_entries, row_ids

if TYPE_CHECKING:
    import dimod

    from qvision.program.binary_program import BinaryProgram, Multipliers

sp = lazy_module("scipy.sparse")

__all__ = ["default_multiplier", "first_order_multipliers", "penalised_form", "penalised_blocks", "to_bqm",
           "objective_bqm", "to_cqm", "PENALISED_BLOCK_ENTRIES", "BQM_COLUMN_TILE"]

BQM_COLUMN_TILE = 256  # variables per column tile when couplings are handed to dimod

PENALISED_BLOCK_ENTRIES = 1 << 18  # couplings per block of penalised_blocks (a few MiB)


def _blocks_of(row_entries: np.ndarray, entries: int) -> list[tuple[int, int]]:
    """Consecutive row ranges whose entries sum to about ``entries`` (at least one row each)."""
    n = len(row_entries)
    if not n:
        return []
    total = np.cumsum(row_entries)
    bounds, first = [], 0
    while first < n:
        base = total[first - 1] if first else 0
        last = max(int(np.searchsorted(total, base + entries, side="right")), first + 1)
        bounds.append((first, min(last, n)))
        first = min(last, n)
    return bounds


def default_multiplier(program: BinaryProgram) -> float:
    """A multiplier that provably makes the feasible optimum the ground state.

    With integer constraint coefficients and right-hand sides, an infeasible ``z``
    violates some row by at least 1, so its penalty is at least ``λ`` and its energy at
    least ``L + λ``, where ``L`` is a lower bound of the objective over all states. Any
    feasible ``z_f`` has energy ``objective(z_f)``, an upper bound of the feasible
    optimum. Hence every ``λ > objective(z_f) − L`` puts every infeasible state above
    the feasible optimum. ``z_f`` is the problem's :attr:`feasible_point` when it gives
    one; otherwise ``objective(z_f)`` is replaced by the upper bound of
    :meth:`objective_bounds`, which is looser. A problem may supply its own, tighter
    proof (``multiplier_bound``); the smaller of the two is used. The returned value adds
    a relative margin of 1e-6.

    Raises
    ------
    ValidationError
        If a row has non-integer coefficients, where the argument does not hold.
    """
    integral = np.concatenate([program.eq_matrix.data, program.eq_rhs])
    if integral.size and not np.allclose(integral, np.round(integral)):
        raise ValidationError(
            "multipliers", "have no provable default because a constraint row has "
            "non-integer coefficients", "pass multipliers= explicitly")
    low, high = program.objective_bounds()
    if program.feasible_point is not None:
        high = float(program.objective(program.feasible_point)[0])
    bound = max(high - low, 0.0)
    if program.multiplier_bound is not None:
        bound = min(bound, program.multiplier_bound)
    return bound * (1 + 1e-6) + 1e-9


def first_order_multipliers(program: BinaryProgram, z: np.ndarray, epsilon: float = 0.01) -> np.ndarray:
    """Per penalty row, multipliers under which no single flip away from the feasible
    ``z`` lowers the energy (thesis 7.3.5, eq. 6.14 from a feasible point).

    Flipping ``k`` changes the objective by ``Δ_k = (1 − 2 z_k) m_k`` and violates every
    row holding ``k`` by one, so each of those ``c_k`` rows takes ``max(0, −Δ_k) / c_k``;
    ``epsilon`` is added to every row.
    """
    z = np.asarray(z, dtype=np.float64)
    delta = (1 - 2 * z) * program.marginal_objective(z)
    g = program.eq_matrix
    rows_of = np.asarray((g != 0).sum(axis=0)).ravel()
    need = np.maximum(-delta, 0.0) / np.maximum(rows_of, 1)
    out = np.zeros(len(program.penalty_rows))
    eq = np.zeros(g.shape[0])
    np.maximum.at(eq, row_ids(g), need[g.indices])
    out[: g.shape[0]] = eq + epsilon
    if len(program.exclusions):
        i, j = program.exclusions[:, 0], program.exclusions[:, 1]
        out[g.shape[0]:] = np.maximum(need[i], need[j]) + epsilon
    return out


def penalised_form(program: BinaryProgram, multipliers: Multipliers = None
                   ) -> tuple[sp.csr_matrix, np.ndarray, float]:
    """``(couplings, linear, offset)`` of :meth:`energy` as one quadratic form.

    ``couplings`` is strictly upper triangular; this is the matrix form of
    :meth:`to_bqm`, for code that evaluates energies without building a BQM.
    Inequality rows carry no penalty (as in :meth:`energy`).
    """
    blocks, linear, offset = penalised_blocks(program, multipliers)
    parts = list(blocks)
    quad = sp.vstack([block for _, block in parts], format="csr") if parts else \
        sp.csr_matrix((program.num_variables,) * 2)
    return quad, linear(), offset


def penalised_blocks(program: BinaryProgram, multipliers: Multipliers = None, entries: int | None = None):
    """:meth:`penalised_form` a block of rows at a time: ``(blocks, linear, offset)``,
    ``blocks`` yielding ``(first_row, couplings of the rows from there)`` and ``linear()``
    complete once they are all read. Each block holds about ``entries`` couplings, so a
    consumer that streams them (:meth:`to_bqm`) never holds ``Gᵀ Λ G`` whole: at 2000
    k-means points its full product would be 16M entries beside an 8M-coupling BQM."""
    lam = program.multiplier_vector(multipliers)
    r = len(program.eq_names)
    lam_eq, lam_excl = lam[:r], lam[r:]
    n = program.num_variables
    # Σ λ_i (G_i z − d_i)² = zᵀ Gᵀ Λ G z − 2 (Gᵀ Λ d)ᵀ z + dᵀ Λ d
    left = (program._eq_matrix_t @ sp.diags(lam_eq)).tocsr()
    offset = program.offset + float(lam_eq @ program.eq_rhs**2)
    excluded = sp.csr_matrix((lam_excl, (program.exclusions[:, 0], program.exclusions[:, 1])), shape=(n, n)) \
        if len(lam_excl) else None
    # rows per block from each row's entries: its couplings and at most Σ |G_r| over its rows
    row_entries = np.diff(program.couplings.indptr) + (left != 0).astype(np.int64) @ np.diff(program.eq_matrix.indptr)
    bounds = _blocks_of(row_entries, PENALISED_BLOCK_ENTRIES if entries is None else entries)
    diagonal = np.zeros(n)

    def blocks():
        for first, last in bounds:
            penalty = (left[first:last] @ program.eq_matrix).tocsr()  # rows first:last of Gᵀ Λ G
            diagonal[first:last] = penalty.diagonal(k=first)
            quad = program.couplings[first:last] + 2.0 * sp.triu(penalty, k=first + 1)
            if excluded is not None:
                quad = quad + excluded[first:last]
            yield first, quad.tocsr()

    def linear() -> np.ndarray:
        return program.linear + diagonal - 2.0 * (program._eq_matrix_t @ (lam_eq * program.eq_rhs))

    return blocks(), linear, offset


def to_bqm(program: BinaryProgram, multipliers: Multipliers = None) -> "dimod.BinaryQuadraticModel":
    """The penalised program as a :class:`dimod.BinaryQuadraticModel`.

    Its energy is :meth:`energy`. The objective's couplings and the constraint matrix
    are compiled once; each call only forms ``Gᵀ diag(λ) G`` and adds it, so a loop
    over multipliers (Lagrangian tuning) costs a few sparse products per step.
    """
    import dimod

    if len(program.ineq_names):
        raise ValidationError(
            "ineq_matrix", f"has {len(program.ineq_names)} inequality rows, which a BQM "
            "cannot hold without slack variables",
            "solve the program with a solver that consumes 'program' (see `qvision solvers`), "
            "or use to_cqm()")
    blocks, linear, offset = penalised_blocks(program, multipliers)
    none = np.zeros(0, dtype=np.int32)
    bqm = dimod.BinaryQuadraticModel.from_numpy_vectors(
        np.zeros(program.num_variables), (none, none, np.zeros(0)), offset, dimod.BINARY)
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
    if program.variables != list(range(program.num_variables)):
        bqm.relabel_variables(dict(enumerate(program.variables)), inplace=True)
    return bqm


def objective_bqm(program: BinaryProgram) -> "dimod.BinaryQuadraticModel":
    """The objective alone (no penalty) as a :class:`dimod.BinaryQuadraticModel`."""
    import dimod

    quad = program.couplings.tocoo()
    return dimod.BinaryQuadraticModel.from_numpy_vectors(
        program.linear, (quad.row, quad.col, quad.data), program.offset, dimod.BINARY,
        variable_order=program.variables)


def to_cqm(program: BinaryProgram) -> "dimod.ConstrainedQuadraticModel":
    """The program as a :class:`dimod.ConstrainedQuadraticModel` (no penalties)."""
    import dimod

    cqm = dimod.ConstrainedQuadraticModel()
    cqm.set_objective(program.objective_bqm())
    for matrix, rhs, names, sense in ((program.eq_matrix, program.eq_rhs, program.eq_names, "=="),
                                      (program.ineq_matrix, program.ineq_rhs, program.ineq_names, "<=")):
        for row, name in enumerate(names):
            terms = [(program.variables[j], float(a)) for j, a in zip(*row_entries(matrix, row))]
            cqm.add_constraint_from_iterable(terms, sense, rhs=float(rhs[row]), label=name)
    for (i, j), name in zip(program.exclusions, program.exclusion_names):
        cqm.add_constraint_from_iterable(
            [(program.variables[i], program.variables[j], 1.0)], "==", rhs=0.0, label=name)
    return cqm
