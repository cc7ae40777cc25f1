"""What MIQP solver plugins share: Hessian regularisation and the solver report.

Branch and bound on a quadratic binary program wants a convex continuous relaxation, which
the objective ``zᵀSz + lᵀz + c`` (``S`` symmetric) rarely has. Four treatments are offered
(thesis 6.3.1 and its generalisations); each changes the objective only by a constant on the
feasible binary set, so the optimum is unchanged and the constant is reported:

``none``
    The objective as it is (a nonconvex MIQP).
``seed``
    The thesis' diagonal ``E`` (eq. 6.18–6.20), generalised: for every equality row with
    unit coefficients ``Σ_{j∈R} z_j = d``, adding ``e Σ_{j∈R} z_j²`` adds ``e·d`` on the
    feasible set. One ``e`` for all such rows, the smallest that makes the Hessian positive
    semidefinite where any ``e`` can.
``shift``
    ``z_i² = z_i`` for binaries, so adding ``δ`` to the diagonal and subtracting it from the
    linear term changes nothing on binaries; ``δ = −λ_min(S)`` makes the relaxation convex.
``qcr``
    The quadratic convex reformulation of Billionnet and Elloumi: the per-variable shift
    ``u`` (``S + diag(u)``, linear ``l − u``) that gives the tightest convex relaxation, read
    off the dual of the semidefinite relaxation (solved with cvxpy).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError
from qvision.lazy import lazy_module
from qvision.params import Choice, Float, Int
from qvision.plugins_api.budget import BudgetError, ProblemSize, magnitude
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver
from qvision.program.binary_program import BinaryProgram
from qvision.program.sparse import row_ids

sp = lazy_module("scipy.sparse")

__all__ = ["REGULARISATIONS", "ConvexForm", "regularise", "min_eigenvalue", "relative_gap",
           "MIQPSolver", "MIQPOutcome"]

REGULARISATIONS = ("none", "seed", "shift", "qcr")
REGULARISATION = Choice("none", REGULARISATIONS, doc="Hessian treatment (module docstring)")

# Eigenvalues this far below zero still count as PSD; shifts add it as a safety margin.
_PSD_TOLERANCE = 1e-8

# More solver threads than this is no machine a MIQP solver runs on (SCIP stops at 64).
MAX_THREADS = 64


@dataclass(frozen=True)
class ConvexForm:
    """An objective ``zᵀ S z + lᵀ z + offset`` equal to the program's objective plus
    ``constant`` on every feasible binary ``z``."""

    quadratic: sp.csr_matrix
    linear: np.ndarray
    offset: float
    constant: float
    method: str
    min_eigenvalue_before: float
    min_eigenvalue_after: float
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def convex(self) -> bool:
        return self.min_eigenvalue_after >= -_PSD_TOLERANCE

    def objective(self, samples) -> np.ndarray:
        z = np.atleast_2d(np.asarray(samples, dtype=np.float64))
        return np.einsum("ij,ij->i", z @ self.quadratic, z) + z @ self.linear + self.offset

    def report(self) -> dict[str, Any]:
        """What ``info["regularisation"]`` holds."""
        return {"method": self.method, "constant": self.constant, "convex": self.convex,
                "min_eigenvalue_before": self.min_eigenvalue_before,
                "min_eigenvalue_after": self.min_eigenvalue_after, **self.detail}


def min_eigenvalue(matrix: sp.spmatrix) -> float:
    """Smallest eigenvalue of a symmetric matrix (dense below 2500 rows, else Lanczos)."""
    n = matrix.shape[0]
    if n == 0:
        return 0.0
    if n <= 2500:
        return float(np.linalg.eigvalsh(matrix.toarray())[0])
    from scipy.sparse.linalg import eigsh

    return float(eigsh(matrix.asfptype(), k=1, which="SA", return_eigenvectors=False)[0])


def relative_gap(incumbent: float | None, bound: float | None) -> float | None:
    """``(incumbent − bound) / |incumbent|``, the convention of Gurobi and SCIP."""
    if incumbent is None or bound is None or not np.isfinite(bound):
        return None
    return float(max(incumbent - bound, 0.0) / max(abs(incumbent), 1e-10))


def regularise(program: BinaryProgram, method: str = "none") -> ConvexForm:
    """The program's objective, convexified by ``method`` (see the module docstring)."""
    REGULARISATION.ensure(method, "regularise()", "method")
    s = ((program.couplings + program.couplings.T) * 0.5).tocsr()
    before = min_eigenvalue(s)
    linear = program.linear.copy()
    if method == "none":
        return ConvexForm(s, linear, program.offset, 0.0, method, before, before)
    if method == "shift":
        delta = max(0.0, -before) + (_PSD_TOLERANCE if before < 0 else 0.0)
        shifted = (s + delta * sp.identity(s.shape[0], format="csr")).tocsr()
        return ConvexForm(shifted, linear - delta, program.offset, 0.0, method, before,
                          before + delta, {"delta": delta})
    if method == "seed":
        return _seed(program, s, linear, before)
    return _qcr(program, s, linear, before)


def _unit_rows(program: BinaryProgram) -> np.ndarray:
    g = program.eq_matrix
    unit = np.ones(g.shape[0], dtype=bool)
    unit[row_ids(g)[g.data != 1.0]] = False
    return unit & (np.diff(g.indptr) > 0)


def _seed(program, s, linear, before) -> ConvexForm:
    unit = _unit_rows(program)
    counts = np.asarray(program.eq_matrix[unit].sum(axis=0)).reshape(-1)
    covered = counts > 0
    detail = {"unit_rows": int(unit.sum()), "uncovered_variables": int((~covered).sum())}

    def shifted(e: float) -> sp.csr_matrix:
        return (s + sp.diags(e * counts)).tocsr()

    if before >= 0:
        e = 0.0
    elif covered.all():
        # Smallest e with S + e·C ⪰ 0, C = diag(counts): e = −λ_min(C^-½ S C^-½).
        scale = sp.diags(1.0 / np.sqrt(counts))
        e = max(0.0, -min_eigenvalue((scale @ s @ scale).tocsr())) * (1 + 1e-9) + _PSD_TOLERANCE
    else:
        e = _smallest_convexifying(shifted, hi=max(1.0, -before))
    if e is None:  # no e convexifies: take the one that convexifies the covered block
        block = s[covered][:, covered]
        scale = sp.diags(1.0 / np.sqrt(counts[covered]))
        e = max(0.0, -min_eigenvalue((scale @ block @ scale).tocsr()))
    quadratic = shifted(e)
    constant = float(e * program.eq_rhs[unit].sum())
    detail["e"] = e
    return ConvexForm(quadratic, linear, program.offset, constant, "seed", before,
                      min_eigenvalue(quadratic), detail)


def _smallest_convexifying(shifted, hi: float, growth: int = 40) -> float | None:
    """Bisection for the smallest e with λ_min(shifted(e)) ≥ 0, or None if none ≤ hi·2^growth."""
    for _ in range(growth):
        if min_eigenvalue(shifted(hi)) >= -_PSD_TOLERANCE:
            break
        hi *= 2.0
    else:
        return None
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if min_eigenvalue(shifted(mid)) >= -_PSD_TOLERANCE else (mid, hi)
    return hi


def _qcr(program: BinaryProgram, s, linear, before) -> ConvexForm:
    try:
        import cvxpy as cp
    except ImportError:
        raise MissingDependencyError("regularisation 'qcr'", "cvxpy") from None
    n = program.num_variables
    lifted = cp.Variable((n + 1, n + 1), PSD=True)  # [[1, xᵀ], [x, X]]
    x, xx = lifted[0, 1:], lifted[1:, 1:]
    diagonal = cp.diag(xx) == x
    constraints = [lifted[0, 0] == 1, diagonal]
    if program.eq_matrix.shape[0]:
        constraints.append(program.eq_matrix @ x == program.eq_rhs)
    if program.ineq_matrix.shape[0]:
        constraints.append(program.ineq_matrix @ x <= program.ineq_rhs)
    sdp = cp.Problem(cp.Minimize(cp.trace(s @ xx) + linear @ x), constraints)
    solver = "CLARABEL" if "CLARABEL" in cp.installed_solvers() else "SCS"
    sdp.solve(solver=solver)
    if diagonal.dual_value is None:
        raise ValidationError("regularisation", f"'qcr' found no SDP solution ({sdp.status})",
                              "use regularisation='shift' or 'seed'")
    u = np.asarray(diagonal.dual_value, dtype=np.float64).reshape(-1)
    quadratic = (s + sp.diags(u)).tocsr()
    after = min_eigenvalue(quadratic)
    correction = max(0.0, -after) + _PSD_TOLERANCE  # the SDP solver's inexactness
    u = u + correction
    quadratic = (s + sp.diags(u)).tocsr()
    detail = {"sdp_bound": float(sdp.value) + program.offset, "sdp_solver": solver,
              "sdp_status": sdp.status}
    return ConvexForm(quadratic, linear - u, program.offset, 0.0, "qcr", before,
                      after + correction, detail)


def quadratic_variable_count(form: ConvexForm) -> int:
    """How many variables appear in a quadratic term (what size-limited licences count)."""
    coo = form.quadratic.tocoo()
    off = coo.row != coo.col
    return int(np.unique(np.concatenate([coo.row[off], coo.col[off]])).size)


def miqp_result(program: BinaryProgram, form: ConvexForm, solutions: list[np.ndarray], *,
                status: str, bound: float | None, runtime: float, time_limit: float | None,
                **extra):
    """The Result of an MIQP solve, with every fact reported in original-objective terms.

    ``bound`` is the solver's bound on the regularised objective; subtracting the
    regularisation's constant makes it a bound on the original objective.
    """
    samples = np.array(solutions, dtype=np.float64).reshape(len(solutions), program.num_variables)
    samples = np.round(samples)  # solvers return binaries within their integrality tolerance
    result = Result.from_samples(program, samples)
    best = result.best_index
    incumbent = None if best is None else float(result.objectives[best])
    bound = None if bound is None or not np.isfinite(bound) else float(bound) - form.constant
    gap = relative_gap(incumbent, bound)
    if status == "time_limit":
        message = (f"time limit of {time_limit} s reached"
                   + ("" if gap is None else f" with gap {gap:.3%}")
                   + "; raise time_limit, or accept the incumbent as unproven")
    elif status == "optimal":
        message = "proven optimal"
    else:
        message = f"solver stopped with status {status!r}"
    result.info.update(status=status, incumbent=incumbent, bound=bound, gap=gap,
                       runtime=runtime, regularisation=form.report(), message=message, **extra)
    return result


@dataclass
class MIQPOutcome:
    """What a backend reports after solving a :class:`ConvexForm`."""

    solutions: list[np.ndarray]
    status: Any                       # the backend's own status code or name
    bound: float | None
    runtime: float
    extra: dict[str, Any] = field(default_factory=dict)


class MIQPSolver(Solver):
    """Base class of MIQP backends: one parameter block, one regularisation step, one report.

    A backend sets ``status_map`` (its own status -> qvision's ``optimal``, ``time_limit``,
    ``infeasible``, ...) and implements :meth:`solve_form`, which receives the regularised
    objective and the shared parameters; extra parameters it declares arrive as keywords.
    """

    consumes = "program"
    time_limit_parameter = "time_limit"
    parameters = {
        "time_limit": Float(None, low=0, low_open=True,
                            doc="seconds; the status is time_limit when it is reached"),
        "mip_gap": Float(0.0, low=0, high=1, doc="relative gap at which the solve stops"),
        "threads": Int(None, low=1, high=MAX_THREADS,
                       doc="solver threads (default: the backend's choice)"),
        "seed": Int(None, low=0, high=2**31 - 1, doc="the backend's random seed"),
        "regularisation": REGULARISATION,
    }
    status_map: ClassVar[dict[Any, str]] = {}
    # Building a model term by term costs about 5 µs and 750 bytes a coupling (measured with
    # pyscipopt here); past this it is more than 7 GiB and 10 minutes before solving starts.
    MAX_COUPLINGS = 10_000_000
    BYTES_PER_COUPLING = 750

    @classmethod
    def check_size(cls, size: ProblemSize, params: dict[str, Any]) -> None:
        if size.couplings > cls.MAX_COUPLINGS:
            raise BudgetError(
                f"{cls.name}: a model of {magnitude(size.couplings)} couplings needs about "
                f"{size.couplings * cls.BYTES_PER_COUPLING / 2**30:.0f} GiB to build; shrink "
                "the problem (windows, fewer candidate pairs) or use a classical baseline")

    def run(self, program: BinaryProgram, *, regularisation: str, time_limit: float | None,
            **options: Any) -> Result:
        form = regularise(program, regularisation)
        outcome = self.solve_form(program, form, time_limit=time_limit, **options)
        status = self.status_map.get(outcome.status, f"{self.name}_status_{outcome.status}")
        if status == "interrupted":  # the backend caught Ctrl-C itself; the user still wants out
            raise KeyboardInterrupt
        return miqp_result(program, form, outcome.solutions, status=status, bound=outcome.bound,
                           runtime=outcome.runtime, time_limit=time_limit, **outcome.extra)

    @abc.abstractmethod
    def solve_form(self, program: BinaryProgram, form: ConvexForm, *, time_limit: float | None,
                   mip_gap: float, threads: int | None, seed: int | None,
                   **options: Any) -> MIQPOutcome:
        """Build the backend's model of ``form`` under the program's constraints and solve it."""
