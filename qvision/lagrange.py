"""Per-row penalty multipliers estimated from samples (thesis eq. 6.13–6.17, 7.3.5).

Each penalty row ``i`` gets ``λ_i = λ_b + λ'_i + λ_off``. For a sample ``z`` that violates
row ``i`` by ``v_i = G_i z − d_i``, the energy the violation saves is estimated by the
cheapest repair of that row alone: dropping the ``v_i`` surplus variables whose removal
costs least (``v_i > 0``), or adding the ``|v_i|`` cheapest missing ones (``v_i < 0``),
with each variable's marginal objective ``m_k = Σ_u w_ku z_u + b_k``. This is eq. 6.14's
``a_i`` (with the sign folded in) generalised to right-hand sides above one and to
under-filled rows, which k-means has. Eq. 6.17 then sets ``λ'_i = saved / v_i² − λ_b + ε``.
"""

from __future__ import annotations

import numpy as np

from .program import BinaryProgram

__all__ = ["marginal_objective", "needed_multipliers", "first_order_multipliers"]


def marginal_objective(program: BinaryProgram, z: np.ndarray) -> np.ndarray:
    """``m_k``: the objective change of switching variable ``k`` on, given the rest of ``z``."""
    coupled = program.couplings @ z + program.couplings.T @ z
    return coupled + program.linear


def needed_multipliers(program: BinaryProgram, z: np.ndarray, epsilon: float) -> np.ndarray:
    """Per penalty row, the multiplier that makes ``z``'s violation of it unprofitable.

    Rows ``z`` satisfies get 0. Equality rows are assumed to have unit coefficients (the
    repair argument counts variables); exclusions are repaired by dropping one of the two.
    """
    z = np.asarray(z, dtype=np.float64)
    m = marginal_objective(program, z)
    g = program.eq_matrix
    residual = g @ z - program.eq_rhs
    out = np.zeros(len(program.penalty_rows))
    for row in np.flatnonzero(np.abs(residual) > 0.5):
        members = g.indices[g.indptr[row]:g.indptr[row + 1]]
        v = int(round(residual[row]))
        # The repair cost is what the violation saves: the cheapest repair of this row alone.
        if v > 0:  # surplus: drop the v members with the largest marginal objective
            on = np.sort(m[members[z[members] > 0.5]])[::-1]
            saved = -float(on[:v].sum())
        else:      # deficit: add the |v| missing members with the smallest marginal objective
            off = np.sort(m[members[z[members] < 0.5]])
            saved = float(off[: -v].sum())
        out[row] = max(saved, 0.0) / v**2 + epsilon
    r = len(program.eq_names)
    if len(program.exclusions):
        i, j = program.exclusions[:, 0], program.exclusions[:, 1]
        both = (z[i] > 0.5) & (z[j] > 0.5)
        saved = np.maximum(-np.maximum(m[i], m[j]), 0.0)  # drop the one that costs least
        out[r:] = np.where(both, saved + epsilon, 0.0)
    return out


def first_order_multipliers(program: BinaryProgram, z: np.ndarray, epsilon: float) -> np.ndarray:
    """Multipliers under which no single flip away from the feasible ``z`` lowers the energy.

    Flipping ``k`` changes the objective by ``Δ_k = (1 − 2 z_k) m_k`` and violates every row
    holding ``k`` by one, so each of those ``c_k`` rows takes ``max(0, −Δ_k) / c_k``
    (thesis 7.3.5: multipliers implied by a feasible balanced k-means solution).
    """
    z = np.asarray(z, dtype=np.float64)
    delta = (1 - 2 * z) * marginal_objective(program, z)
    g = program.eq_matrix.tocsr()
    rows_of = np.asarray((g != 0).sum(axis=0)).ravel()
    need = np.maximum(-delta, 0.0) / np.maximum(rows_of, 1)
    out = np.zeros(len(program.penalty_rows))
    per_entry = need[g.indices]
    row_id = np.repeat(np.arange(g.shape[0]), np.diff(g.indptr))
    eq = np.zeros(g.shape[0])
    np.maximum.at(eq, row_id, per_entry)
    out[: g.shape[0]] = eq + epsilon
    if len(program.exclusions):
        i, j = program.exclusions[:, 0], program.exclusions[:, 1]
        out[g.shape[0]:] = np.maximum(need[i], need[j]) + epsilon
    return out
