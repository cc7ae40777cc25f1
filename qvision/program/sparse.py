"""Small CSR helpers shared by the program, the MIQP solvers and the multiplier estimates."""

from __future__ import annotations

import numpy as np

from qvision.lazy import lazy_module

sp = lazy_module("scipy.sparse")

__all__ = ["row_ids", "row_entries"]


def row_ids(matrix: sp.csr_matrix) -> np.ndarray:
    """The row of every stored entry, aligned with ``matrix.indices`` and ``matrix.data``."""
    return np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr))


def row_entries(matrix: sp.csr_matrix, row: int) -> tuple[np.ndarray, np.ndarray]:
    """Column indices and values of one row, as views into the matrix's arrays."""
    lo, hi = matrix.indptr[row], matrix.indptr[row + 1]
    return matrix.indices[lo:hi], matrix.data[lo:hi]
