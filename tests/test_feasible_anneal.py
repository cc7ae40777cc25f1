"""The constraint-preserving annealer: its moves stay feasible, its energy changes are the
objective's, and its answers agree with exact solvers."""

import numpy as np
import pytest

import qvision
from qvision.plugins.feasible_anneal import move_energy
from qvision.problems.kmeans import generate_clusters
from qvision.problems.mot import synthetic_scenario
from qvision.testing import check_solver


@pytest.mark.parametrize("make", [
    lambda: generate_clusters((4, 3, 5), seed=0).problem(),
    lambda: synthetic_scenario(6, 3, sigma=0.3, max_gap=3, seed=1).problem,
    lambda: synthetic_scenario(4, 4, sigma=0.3, max_gap=2, num_tracks=3, seed=2).problem,
])
def test_random_moves_stay_feasible_and_change_the_objective_as_computed(make):
    problem = make()
    program = problem.compile()
    rng = np.random.default_rng(0)
    chains = problem.feasible_chains(16, rng)
    symmetric = (program.couplings + program.couplings.T).toarray()
    for _ in range(60):
        before = chains.samples()
        assert program.is_feasible(before).all()
        variables, directions = chains.propose(rng)
        marginal = before @ symmetric + program.linear
        predicted = move_energy(marginal, symmetric, variables, directions)
        accept = rng.random(16) < 0.7
        chains.accept(accept)
        after = chains.samples()
        assert program.is_feasible(after).all()
        actual = program.objective(after) - program.objective(before)
        np.testing.assert_allclose(actual[accept], predicted[accept], atol=1e-9)
        np.testing.assert_array_equal(after[~accept], before[~accept])
        # The move turns exactly the variables it names on or off.
        changed = after.astype(int) - before.astype(int)
        for r in np.flatnonzero(accept):
            expected = np.zeros(program.num_variables, dtype=int)
            np.add.at(expected, variables[r], directions[r])
            np.testing.assert_array_equal(changed[r], expected)


def test_conforms_and_matches_exhaustive_on_both_families():
    assert check_solver("feasible-anneal", {"seed": 0, "num_reads": 20, "num_sweeps": 100})
    cases = [(generate_clusters((5, 5, 5), seed=4).problem(), "exhaustive"),
             (synthetic_scenario(3, 3, sigma=0.4, max_gap=2, seed=0).problem, "exhaustive")]
    if qvision.get_solver("scip").is_available():  # a window too large to enumerate
        cases.append((synthetic_scenario(8, 4, sigma=0.4, max_gap=3, seed=0).problem, "scip"))
    for problem, reference in cases:
        exact = qvision.solve(problem, reference)
        assert exact.info["status"] == "optimal"
        sol = qvision.solve(problem, "feasible-anneal", seed=0, num_reads=20, num_sweeps=100)
        assert sol.result.feasible.all()
        assert sol.objective == pytest.approx(exact.objective)


def test_a_family_without_moves_is_told_what_to_use_instead():
    from qvision.problems.mot import TrackStitching

    with pytest.raises(qvision.UnsupportedProblemError, match="feasible move set.*neal"):
        problem = TrackStitching.__new__(TrackStitching)
        qvision.get_solver("feasible-anneal").check_problem(problem)
    with pytest.raises(qvision.UnsupportedProblemError):
        qvision.solve(qvision.BinaryProgram(range(3), np.eye(3)), "feasible-anneal")


def test_degenerate_and_oversized_inputs():
    from qvision.problems.kmeans import BalancedKMeans
    from qvision.problems.mot import FrameAssignmentMOT

    empty = qvision.solve(FrameAssignmentMOT([0, 0, 0], np.zeros((0, 3)), 2), "feasible-anneal")
    assert empty.feasible and empty.objective == pytest.approx(0.0)
    points = np.random.default_rng(0).normal(size=(5, 2))
    single = qvision.solve(BalancedKMeans(points, [5]), "feasible-anneal", seed=0)
    assert single.objective == pytest.approx(qvision.solve(BalancedKMeans(points, [5]),
                                                           "exhaustive").objective)
    big = generate_clusters((300, 300, 300), seed=0).problem()
    with pytest.raises(qvision.BudgetError, match="GiB; lower num_reads"):
        qvision.solve(big, "feasible-anneal", num_reads=1_000_000)
