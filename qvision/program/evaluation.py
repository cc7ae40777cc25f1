"""What a :class:`~qvision.BinaryProgram` says of samples: objective, residuals,
violations, feasibility, marginals.

Every method takes a matrix of samples (one per row) and is one sparse matrix product,
never a Python loop over samples or variables. This is the only place the objective
``zᵀQz + bᵀz + c`` is evaluated; families that score their own answers encode them and
call :meth:`ProgramEvaluation.objective`.

>>> from qvision import BinaryProgram
>>> program = BinaryProgram(["a", "b"], [[0, 2], [0, 0]], [-1, -1], eq_matrix=[[1, 1]], eq_rhs=[1])
>>> program.objective([[1, 0], [1, 1]]).tolist(), program.is_feasible([[1, 0], [1, 1]]).tolist()
([-1.0, 0.0], [True, False])
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import lazy_module

sp = lazy_module("scipy.sparse")

__all__ = ["ProgramEvaluation", "columns_of"]


def columns_of(variables: Sequence[Hashable], labels: Sequence[Hashable], field: str) -> np.ndarray:
    """Where each of ``variables`` sits among ``labels`` (columns of samples so labelled);
    a variable missing from ``labels`` is a :class:`ValidationError` naming ``field``."""
    position = {v: k for k, v in enumerate(labels)}
    try:
        return np.fromiter((position[v] for v in variables), dtype=np.int64, count=len(variables))
    except KeyError as missing:
        raise ValidationError(field, f"lack variable {missing.args[0]!r}",
                              "give a value for every variable of the program") from None


class ProgramEvaluation:
    """Evaluation of samples against a program's data (mixed into :class:`~qvision.BinaryProgram`)."""

    variables: list
    couplings: "sp.csr_matrix"
    linear: np.ndarray
    offset: float
    eq_matrix: "sp.csr_matrix"
    eq_rhs: np.ndarray
    ineq_matrix: "sp.csr_matrix"
    ineq_rhs: np.ndarray
    exclusions: np.ndarray
    implied_matrix: "sp.csr_matrix"
    implied_rhs: np.ndarray
    _eq_matrix_t: "sp.csr_matrix"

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
