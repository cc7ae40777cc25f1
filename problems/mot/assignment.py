"""Minimum-cost assignment for the tracking family, by scipy's sparse bipartite matching.

:func:`scipy.optimize.linear_sum_assignment` solves the same problem, but importing
``scipy.optimize`` takes 0.3–0.4 s here, a fifth of the time ``qvision track`` needs for a
180-frame sequence from interpreter start; ``scipy.sparse.csgraph`` takes 0.1 s.
"""

from __future__ import annotations

import numpy as np

__all__ = ["min_cost_assignment"]


def min_cost_assignment(cost) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of a minimum-cost assignment that uses every row or every column
    (whichever side is smaller), rows ascending, as ``linear_sum_assignment`` returns them.

    >>> rows, cols = min_cost_assignment([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0]])
    >>> rows.tolist(), cols.tolist()
    ([0, 1], [1, 0])
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    cost = np.asarray(cost, dtype=float)
    if cost.ndim != 2:
        raise ValueError(f"cost must be a matrix, got shape {cost.shape}")
    if cost.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if not np.isfinite(cost).all():
        raise ValueError("cost holds NaN or infinite entries")
    flip = cost.shape[0] > cost.shape[1]
    matrix = cost.T if flip else cost
    # csgraph reads a stored zero as a missing edge: shift every entry above zero (a
    # constant added to all entries leaves the optimum where it is, as every assignment
    # has the same number of pairs).
    shifted = matrix - matrix.min() + 1.0
    rows = np.arange(matrix.shape[0])
    cols = min_weight_full_bipartite_matching(csr_matrix(shifted))[1].astype(np.int64)
    if flip:
        order = np.argsort(cols)
        return cols[order], rows[order]
    return rows, cols
