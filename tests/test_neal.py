"""Simulated annealing against the exact optimum."""

import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import generate_clusters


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


def test_polish_ends_every_sample_in_a_single_flip_local_minimum_and_never_worsens():
    problem = generate_clusters((6, 6, 6), seed=2).problem()
    rough = qvision.solve(problem, "neal", num_reads=40, num_sweeps=3, seed=1)
    polished = qvision.solve(problem, "neal", num_reads=40, num_sweeps=3, seed=1, post=["polish"])
    program, result = polished.program, polished.result
    lam = rough.info["multipliers"]
    before, after = result.samples[:40], result.samples[40:]
    np.testing.assert_array_equal(before, rough.result.samples)
    e_before, e_after = program.energy(before, lam), program.energy(after, lam)
    assert np.all(e_after <= e_before + 1e-9)  # each start walked downhill, in order
    flips = np.eye(program.num_variables, dtype=np.uint8)
    for z, e in zip(after, e_after):  # no single flip lowers the energy any further
        neighbours = (z[None, :] ^ flips).astype(float)
        assert program.energy(neighbours, lam).min() >= e - 1e-9
    report = polished.polish
    assert report["improved"] == int((e_after < e_before - 1e-9).sum()) > 0
    if rough.objective is not None:
        assert polished.objective <= rough.objective + 1e-9
