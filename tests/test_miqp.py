"""Hessian regularisation: each variant keeps the objective on the feasible set (up to the
reported constant) and convexifies, checked by brute force and by eigenvalues."""

import numpy as np
import pytest
from conftest import all_states

import qvision
from qvision import BinaryProgram
from qvision.plugins_api.miqp import min_eigenvalue, regularise
from qvision.problems.kmeans import generate_clusters

cvxpy = pytest.importorskip("cvxpy")


def constrained_program(seed):
    rng = np.random.default_rng(seed)
    n = 8
    q = rng.normal(size=(n, n))
    g = np.zeros((3, n))
    g[0, :4] = 1
    g[1, 4:] = 1
    g[2, [0, 4]] = 1
    return BinaryProgram(range(n), q, rng.normal(size=n), 0.3, eq_matrix=g, eq_rhs=[2, 2, 1],
                         exclusions=[[1, 5]])


@pytest.mark.parametrize("method", ["none", "seed", "shift", "qcr"])
@pytest.mark.parametrize("seed", [0, 1])
def test_regularised_objective_differs_by_the_reported_constant_on_feasible_states(method, seed):
    program = constrained_program(seed)
    z = all_states(program.num_variables)
    feasible = program.is_feasible(z)
    form = regularise(program, method)
    np.testing.assert_allclose(form.objective(z[feasible]),
                               program.objective(z[feasible]) + form.constant, atol=1e-7)
    assert min_eigenvalue(form.quadratic) == pytest.approx(form.min_eigenvalue_after, abs=1e-7)
    if method in ("shift", "qcr"):
        assert form.convex
        # Shift and QCR change nothing on any binary state, feasible or not.
        np.testing.assert_allclose(form.objective(z), program.objective(z), atol=1e-7)


def test_seed_regularisation_on_balanced_kmeans_is_the_thesis_diagonal():
    problem = generate_clusters((4, 4, 4), seed=0).problem()
    program = problem.compile()
    form = regularise(program, "seed")
    assert form.min_eigenvalue_before < 0 and form.convex
    # Every variable sits in one point row and one cluster row: e is added twice.
    np.testing.assert_allclose(form.quadratic.diagonal(), 2 * form.detail["e"])
    # Constant: e times the sum of right-hand sides (12 point rows of 1, clusters of 4).
    assert form.constant == pytest.approx(form.detail["e"] * (12 + 12))
    # The smallest e: a little less no longer convexifies.
    smaller = (form.quadratic - 0.02 * form.detail["e"] * 2 * np.eye(program.num_variables))
    assert np.linalg.eigvalsh(np.asarray(smaller))[0] < 0


def relaxation_bound(form, program):
    x = cvxpy.Variable(program.num_variables)
    q = form.quadratic.toarray()
    q = (q + q.T) / 2 + 1e-9 * np.eye(len(q))
    constraints = [x >= 0, x <= 1, program.eq_matrix.toarray() @ x == program.eq_rhs]
    problem = cvxpy.Problem(cvxpy.Minimize(cvxpy.quad_form(x, cvxpy.psd_wrap(q))
                                           + form.linear @ x + form.offset), constraints)
    problem.solve(solver="CLARABEL")
    return problem.value - form.constant


def test_qcr_gives_the_tightest_valid_relaxation_bound():
    problem = generate_clusters((3, 3), seed=4).problem()
    program = problem.compile()
    optimum = qvision.solve(problem, solver="exhaustive").objective
    bounds = {m: relaxation_bound(regularise(program, m), program) for m in ("shift", "seed", "qcr")}
    assert all(b <= optimum + 1e-6 for b in bounds.values())
    assert bounds["qcr"] >= bounds["shift"] - 1e-5 and bounds["qcr"] >= bounds["seed"] - 1e-5
    assert regularise(program, "qcr").detail["sdp_bound"] == pytest.approx(bounds["qcr"], abs=1e-4)


def test_unknown_regularisation_lists_the_valid_ones():
    with pytest.raises(qvision.ValidationError, match="qcr"):
        regularise(constrained_program(0), "cholesky")


def test_a_backend_that_caught_ctrl_c_raises_keyboard_interrupt():
    """SCIP and Gurobi catch SIGINT themselves and report it as a status; qvision turns that
    back into KeyboardInterrupt, so a windowed run stops instead of going on to the next window."""
    from qvision import BinaryProgram
    from qvision.plugins_api.miqp import MIQPOutcome, MIQPSolver

    class Interrupted(MIQPSolver):
        name = "interrupted-test"
        status_map = {"userinterrupt": "interrupted", "done": "optimal"}
        answer = "userinterrupt"

        def solve_form(self, program, form, **options):
            return MIQPOutcome([np.zeros(program.num_variables)], self.answer, None, 0.0, {})

    program = BinaryProgram(["a", "b"], np.zeros((2, 2)), [1.0, 1.0])
    with pytest.raises(KeyboardInterrupt):
        Interrupted().run(program, regularisation="none", time_limit=None, mip_gap=0.0, threads=None, seed=None)
    Interrupted.answer = "done"
    result = Interrupted().run(program, regularisation="none", time_limit=None, mip_gap=0.0, threads=None, seed=None)
    assert result.info["status"] == "optimal"
