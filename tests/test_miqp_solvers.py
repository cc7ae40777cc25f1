"""Gurobi and SCIP against the exhaustive optimum, their reports, and their limits."""

import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import generate_clusters

REGULARISATIONS = ["none", "seed", "shift", "qcr"]


@pytest.fixture(scope="module", params=[0, 1])
def twelve_points(request):
    problem = generate_clusters((4, 4, 4), seed=request.param).problem()
    return problem, qvision.solve(problem, solver="exhaustive").objective


def check_report(sol, optimum):
    info = sol.info
    assert info["status"] == "optimal"
    assert sol.objective == pytest.approx(optimum, rel=1e-7)
    assert info["incumbent"] == pytest.approx(sol.objective)
    assert info["bound"] <= sol.objective + 1e-6 * abs(sol.objective)
    assert info["gap"] == pytest.approx(0.0, abs=1e-6)
    assert info["runtime"] >= 0 and "regularisation" in info


@pytest.mark.parametrize("regularisation", REGULARISATIONS)
def test_gurobi_finds_the_exhaustive_optimum(twelve_points, regularisation):
    pytest.importorskip("gurobipy")
    problem, optimum = twelve_points
    sol = qvision.solve(problem, solver="gurobi", regularisation=regularisation, seed=0)
    check_report(sol, optimum)
    assert sol.info["regularisation"]["method"] == regularisation


@pytest.mark.parametrize("regularisation", REGULARISATIONS)
@pytest.mark.parametrize("formulation", ["epigraph", "linearised"])
def test_scip_finds_the_exhaustive_optimum(twelve_points, regularisation, formulation):
    pytest.importorskip("pyscipopt")
    problem, optimum = twelve_points
    sol = qvision.solve(problem, solver="scip", regularisation=regularisation,
                        formulation=formulation)
    check_report(sol, optimum)


@pytest.mark.parametrize("setting", ["off", "fast", "aggressive"])
def test_scip_without_or_with_more_cuts_and_heuristics_finds_the_exhaustive_optimum(twelve_points, setting):
    pytest.importorskip("pyscipopt")
    problem, optimum = twelve_points
    sol = qvision.solve(problem, solver="scip", formulation="linearised", separating=setting,
                        heuristics=setting)
    check_report(sol, optimum)
    with pytest.raises(qvision.ValidationError, match="separating"):
        qvision.solve(problem, solver="scip", separating="none")


@pytest.mark.slow
def test_scip_proves_optimality_on_thirty_points():
    pytest.importorskip("pyscipopt")
    problem = generate_clusters((10, 10, 10), seed=0).problem()
    sol = qvision.solve(problem, solver="scip", formulation="linearised", time_limit=300)
    assert sol.info["status"] == "optimal"
    assert sol.info["gap"] == pytest.approx(0.0, abs=1e-9)
    # Independent checks: the answer is balanced, and no classical restart beats it.
    assert sol.best.sizes == (10, 10, 10)
    baseline = qvision.solve(problem, solver="balanced-kmeans", n_init=20, seed=0)
    assert sol.objective <= baseline.objective + 1e-9
    assert sol.objective == pytest.approx(problem.objective_of(sol.best.labels))


def test_scip_time_limit_is_reported_with_advice():
    pytest.importorskip("pyscipopt")
    problem = generate_clusters((10, 10, 10), seed=0).problem()
    sol = qvision.solve(problem, solver="scip", time_limit=0.5)
    assert sol.info["status"] == "time_limit"
    assert "raise time_limit" in sol.info["message"]


def test_gurobi_licence_limit_is_a_clear_error():
    pytest.importorskip("gurobipy")
    problem = generate_clusters((34, 33, 33), seed=0).problem()  # 3 x 100 = 300 variables
    with pytest.raises(qvision.LicenceError) as error:
        qvision.solve(problem, solver="gurobi", time_limit=5)
    message = str(error.value)
    assert "200 variables" in message and "300 variables" in message and "scip" in message


def test_solvers_handle_exclusions_and_inequalities():
    pytest.importorskip("pyscipopt")
    pytest.importorskip("gurobipy")
    rng = np.random.default_rng(5)
    n = 9
    program = qvision.BinaryProgram(range(n), rng.normal(size=(n, n)), rng.normal(size=n),
                                    eq_matrix=np.ones((1, n)), eq_rhs=[4],
                                    ineq_matrix=[[1, 1, 1, 0, 0, 0, 0, 0, 0]], ineq_rhs=[1],
                                    exclusions=[[3, 4], [5, 6]])
    from conftest import all_states

    z = all_states(n)
    optimum = program.objective(z)[program.is_feasible(z)].min()
    for solver in ("gurobi", "scip"):
        sol = qvision.solve(program, solver=solver)
        assert sol.objective == pytest.approx(optimum)
        assert program.is_feasible(sol.best_sample).all()
