"""Penalties and their multipliers: the energy samplers see, and the bounds that make
the feasible optimum its ground state.

With one multiplier ``λ`` per penalty row (DESIGN.md)::

    energy(z) = objective(z) + Σ_i λ_i (G_i z − d_i)² + Σ_e λ_e z_i z_j

:mod:`qvision.solving.multipliers` escalates from the first-order estimate here to the provable
bound; :mod:`qvision.program.conversions` writes the penalised form as a BQM.

>>> from qvision import BinaryProgram
>>> program = BinaryProgram(["a", "b"], linear=[-1, -1], eq_matrix=[[1, 1]], eq_rhs=[1])
>>> program.energy([[1, 1]], multipliers=3.0).tolist()  # objective -2, violation 1, λ 3
[1.0]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Union

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.sparse import row_ids

sp = lazy_module("scipy.sparse")

__all__ = ["Multipliers", "ProgramPenalties"]

Multipliers = Union[float, Sequence[float], np.ndarray, Mapping[str, float], None]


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


class ProgramPenalties:
    """Penalty terms and multipliers of a program (mixed into :class:`~qvision.BinaryProgram`)."""

    eq_names: list
    exclusion_names: list
    feasible_point: np.ndarray | None
    multiplier_bound: float | None
    row_multipliers: np.ndarray | None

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

    def default_multiplier(self) -> float:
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
        integral = np.concatenate([self.eq_matrix.data, self.eq_rhs])
        if integral.size and not np.allclose(integral, np.round(integral)):
            raise ValidationError(
                "multipliers", "have no provable default because a constraint row has "
                "non-integer coefficients", "pass multipliers= explicitly")
        low, high = self.objective_bounds()
        if self.feasible_point is not None:
            high = float(self.objective(self.feasible_point)[0])
        bound = max(high - low, 0.0)
        if self.multiplier_bound is not None:
            bound = min(bound, self.multiplier_bound)
        return bound * (1 + 1e-6) + 1e-9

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

    def first_order_multipliers(self, z: np.ndarray, epsilon: float = 0.01) -> np.ndarray:
        """Per penalty row, multipliers under which no single flip away from the feasible
        ``z`` lowers the energy (thesis 7.3.5, eq. 6.14 from a feasible point).

        Flipping ``k`` changes the objective by ``Δ_k = (1 − 2 z_k) m_k`` and violates every
        row holding ``k`` by one, so each of those ``c_k`` rows takes ``max(0, −Δ_k) / c_k``;
        ``epsilon`` is added to every row.
        """
        z = np.asarray(z, dtype=np.float64)
        delta = (1 - 2 * z) * self.marginal_objective(z)
        g = self.eq_matrix
        rows_of = np.asarray((g != 0).sum(axis=0)).ravel()
        need = np.maximum(-delta, 0.0) / np.maximum(rows_of, 1)
        out = np.zeros(len(self.penalty_rows))
        eq = np.zeros(g.shape[0])
        np.maximum.at(eq, row_ids(g), need[g.indices])
        out[: g.shape[0]] = eq + epsilon
        if len(self.exclusions):
            i, j = self.exclusions[:, 0], self.exclusions[:, 1]
            out[g.shape[0]:] = np.maximum(need[i], need[j]) + epsilon
        return out

    def penalised_form(self, multipliers: Multipliers = None
                       ) -> tuple[sp.csr_matrix, np.ndarray, float]:
        """``(couplings, linear, offset)`` of :meth:`energy` as one quadratic form.

        ``couplings`` is strictly upper triangular; this is the matrix form of
        :meth:`to_bqm`, for code that evaluates energies without building a BQM.
        Inequality rows carry no penalty (as in :meth:`energy`).
        """
        blocks, linear, offset = self.penalised_blocks(multipliers)
        parts = list(blocks)
        quad = sp.vstack([block for _, block in parts], format="csr") if parts else \
            sp.csr_matrix((self.num_variables,) * 2)
        return quad, linear(), offset

    def penalised_blocks(self, multipliers: Multipliers = None, entries: int | None = None):
        """:meth:`penalised_form` a block of rows at a time: ``(blocks, linear, offset)``,
        ``blocks`` yielding ``(first_row, couplings of the rows from there)`` and ``linear()``
        complete once they are all read. Each block holds about ``entries`` couplings, so a
        consumer that streams them (:meth:`to_bqm`) never holds ``Gᵀ Λ G`` whole: at 2000
        k-means points its full product would be 16M entries beside an 8M-coupling BQM."""
        lam = self.multiplier_vector(multipliers)
        r = len(self.eq_names)
        lam_eq, lam_excl = lam[:r], lam[r:]
        n = self.num_variables
        # Σ λ_i (G_i z − d_i)² = zᵀ Gᵀ Λ G z − 2 (Gᵀ Λ d)ᵀ z + dᵀ Λ d
        left = (self._eq_matrix_t @ sp.diags(lam_eq)).tocsr()
        offset = self.offset + float(lam_eq @ self.eq_rhs**2)
        excluded = sp.csr_matrix((lam_excl, (self.exclusions[:, 0], self.exclusions[:, 1])), shape=(n, n)) \
            if len(lam_excl) else None
        # rows per block from each row's entries: its couplings and at most Σ |G_r| over its rows
        row_entries = np.diff(self.couplings.indptr) + (left != 0).astype(np.int64) @ np.diff(self.eq_matrix.indptr)
        bounds = _blocks_of(row_entries, PENALISED_BLOCK_ENTRIES if entries is None else entries)
        diagonal = np.zeros(n)

        def blocks():
            for first, last in bounds:
                penalty = (left[first:last] @ self.eq_matrix).tocsr()  # rows first:last of Gᵀ Λ G
                diagonal[first:last] = penalty.diagonal(k=first)
                quad = self.couplings[first:last] + 2.0 * sp.triu(penalty, k=first + 1)
                if excluded is not None:
                    quad = quad + excluded[first:last]
                yield first, quad.tocsr()

        def linear() -> np.ndarray:
            return self.linear + diagonal - 2.0 * (self._eq_matrix_t @ (lam_eq * self.eq_rhs))

        return blocks(), linear, offset
