"""Simulated annealing against the exact optimum."""

import numpy as np
import pytest

import qvision


def test_neal_reaches_the_exhaustive_optimum_on_ten_points_in_two_clusters(small_task):
    problem = small_task.problem()
    exact = qvision.solve(problem, solver="exhaustive")
    annealed = qvision.solve(problem, solver="neal", num_reads=200, seed=1)
    assert annealed.objective == pytest.approx(exact.objective)
    assert annealed.result.num_reads == 200
    assert 0 < annealed.result.feasible_fraction <= 1
    np.testing.assert_array_equal(annealed.result.feasible,
                                  annealed.program.is_feasible(annealed.result.samples))


def test_neal_energies_are_the_penalised_energies(small_task):
    sol = qvision.solve(small_task.problem(), solver="neal", num_reads=20, seed=3, multipliers=7.0)
    np.testing.assert_allclose(sol.result.energies, sol.program.energy(sol.result.samples, 7.0))
    assert sol.info["multipliers"] == 7.0


def test_no_feasible_sample_gives_no_answer(small_task):
    # Zero multipliers: the all-zeros state (objective 0) is the ground state and infeasible.
    sol = qvision.solve(small_task.problem(), solver="neal", num_reads=10, seed=0,
                        multipliers=0.0)
    assert not sol.feasible
    assert sol.best is None and sol.objective is None
    assert "no feasible sample" in sol.message
