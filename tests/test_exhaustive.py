"""The exhaustive solver against a brute force over all 2**n states, evaluated with numpy."""

import math

import numpy as np
import pytest
from conftest import all_states
from scipy.special import logsumexp

import qvision
from qvision import BinaryProgram
from qvision.problems.kmeans import generate_clusters


@pytest.mark.parametrize("sizes, seed", [((3, 3), 0), ((2, 2, 2), 1), ((2, 3), 2), ((1, 2, 2), 3)])
def test_feasible_space_search_matches_brute_force(sizes, seed):
    problem = generate_clusters(sizes, seed=seed).problem()
    program = problem.compile()
    z = all_states(program.num_variables)
    feasible = program.is_feasible(z)
    objective = program.objective(z)[feasible]
    temperature = 0.7

    sol = qvision.solve(problem, solver="exhaustive", temperature=temperature, num_samples=3)
    assert sol.objective == pytest.approx(objective.min())
    assert sol.info["num_feasible"] == feasible.sum()
    assert sol.info["log_partition"] == pytest.approx(logsumexp(-objective / temperature))
    distinct = math.factorial(sum(sizes)) // math.prod(math.factorial(s) for s in sizes)
    assert sol.info["num_states_visited"] * sol.info["symmetry"] == distinct
    # The three lowest distinct states, in order.
    assert np.all(np.diff(sol.result.energies) >= 0)

    full = qvision.solve(problem, solver="exhaustive", use_structure=False,
                         temperature=temperature)
    assert full.info["mode"] == "all-states"
    assert full.objective == pytest.approx(sol.objective)
    assert full.info["log_partition"] == pytest.approx(sol.info["log_partition"])
    assert full.info["num_feasible"] == sol.info["num_feasible"]


def test_all_states_search_on_a_bare_program(rng):
    n = 10
    q = rng.normal(size=(n, n))
    program = BinaryProgram(range(n), q, eq_matrix=np.ones((1, n)), eq_rhs=[4])
    z = all_states(n)
    direct = np.einsum("mi,ij,mj->m", z, q, z)
    best = direct[z.sum(axis=1) == 4].min()
    result = qvision.solve(program, solver="exhaustive", num_samples=5, chunk_size=100).result
    assert result.objectives[0] == pytest.approx(best)
    assert result.feasible[0]
    assert result.info["num_feasible"] == math.comb(n, 4)


@pytest.mark.parametrize("chunk_size", [1, 7, 64, 1 << 16])
def test_split_evaluation_of_all_states_matches_direct_products(rng, chunk_size):
    """Every kind of row at once, with chunk sizes that leave 0..n high bits per block."""
    n = 9
    q = rng.normal(size=(n, n))
    eq = rng.integers(0, 2, size=(2, n))
    ineq = rng.integers(0, 3, size=(1, n))
    program = BinaryProgram(range(n), q, rng.normal(size=n), 0.5,
                            eq_matrix=eq, eq_rhs=[2, 3], ineq_matrix=ineq, ineq_rhs=[4],
                            exclusions=[[0, 5], [2, 7]])
    lam = [1.5, 2.0, 0.7, 3.0]
    z = all_states(n)
    feasible = ((z @ eq.T == [2, 3]).all(axis=1) & (z @ ineq.T <= 4).all(axis=1)
                & (z[:, 0] * z[:, 5] == 0) & (z[:, 2] * z[:, 7] == 0))
    direct = np.einsum("mi,ij,mj->m", z, q, z) + z @ program.linear - np.diag(q) @ z.T + 0.5
    energy = (direct + 1.5 * (z @ eq[0] - 2)**2 + 2.0 * (z @ eq[1] - 3)**2
              + 0.7 * z[:, 0] * z[:, 5] + 3.0 * z[:, 2] * z[:, 7])
    result = qvision.solve(program, solver="exhaustive", num_samples=6, multipliers=lam,
                           chunk_size=chunk_size, temperature=0.8).result
    # inequality rows carry no penalty, so feasible states come first, each part by energy
    order = np.lexsort((energy, ~feasible))[:6]
    np.testing.assert_allclose(result.energies, energy[order])
    np.testing.assert_allclose(result.objectives, direct[order])
    np.testing.assert_array_equal(result.feasible, feasible[order])
    assert result.info["num_feasible"] == feasible.sum()
    assert result.info["log_partition"] == pytest.approx(logsumexp(-direct[feasible] / 0.8))


def test_unconstrained_all_states_search_needs_no_feasibility_test(rng):
    n = 12
    q = rng.normal(size=(n, n))
    program = BinaryProgram(range(n), q)
    z = all_states(n)
    direct = np.einsum("mi,ij,mj->m", z, q, z)
    result = qvision.solve(program, solver="exhaustive", num_samples=3, chunk_size=256).result
    np.testing.assert_allclose(result.objectives, np.sort(direct)[:3])
    assert result.info["num_feasible"] == 1 << n
    assert result.info["log_partition"] == pytest.approx(logsumexp(-direct))


def test_fifteen_points_in_three_clusters_visits_every_balanced_partition():
    problem = generate_clusters((5, 5, 5), seed=0).problem()
    sol = qvision.solve(problem, solver="exhaustive", num_samples=1)
    assert sol.info["num_states_visited"] == 126_126
    assert sol.info["num_feasible"] == 126_126 * 6
    assert np.isfinite(sol.info["log_partition"])
    baseline = qvision.solve(problem, solver="balanced-kmeans", n_init=5, seed=0)
    assert sol.objective <= baseline.objective + 1e-9


def test_state_budget_is_a_clear_error():
    problem = generate_clusters((5, 5, 5), seed=0).problem()
    with pytest.raises(qvision.StateBudgetError, match="max_states") as error:
        qvision.solve(problem, solver="exhaustive", max_states=1000)
    assert isinstance(error.value, ValueError)
    with pytest.raises(qvision.StateBudgetError, match="2\\*\\*n"):
        qvision.solve(problem, solver="exhaustive", use_structure=False)
