"""The exhaustive solver against a brute force over all 2**n states, evaluated with numpy."""

import math

import numpy as np
import pytest
from scipy.special import logsumexp

import qvision
from qvision import BinaryProgram
from qvision.problems.kmeans import generate_clusters

from conftest import all_states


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
