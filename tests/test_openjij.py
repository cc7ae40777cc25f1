"""The openjij plugin: seeded reads that differ, reproducibly, and both methods correct."""

import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import generate_clusters
from qvision.testing import check_solver

pytest.importorskip("openjij")


def test_seeded_reads_are_distinct_trajectories_and_repeat_with_the_seed():
    import openjij

    problem = generate_clusters((6, 6, 6), seed=0).problem()
    program = problem.compile()
    bqm = program.to_bqm(3.0)
    # OpenJij up to 0.9 repeated one trajectory per seeded call (the plugin seeds each read
    # itself); newer releases do not. Either way the plugin's reads must differ.
    openjij.SASampler().sample(bqm, num_reads=10, num_sweeps=20, seed=5)
    first = qvision.solve(problem, "openjij", num_reads=10, num_sweeps=20, seed=5,
                          multipliers=3.0)
    again = qvision.solve(problem, "openjij", num_reads=10, num_sweeps=20, seed=5,
                          multipliers=3.0)
    assert first.result.num_reads == 10
    assert len(np.unique(first.result.samples, axis=0)) > 1
    np.testing.assert_array_equal(first.result.samples, again.result.samples)
    np.testing.assert_allclose(first.result.energies,
                               program.energy(first.result.samples, 3.0))


def test_quantum_method_conforms_and_defaults_reach_the_optimum():
    assert check_solver("openjij", {"method": "sqa", "num_reads": 30, "seed": 0})
    problem = generate_clusters((4, 4, 4), seed=1).problem()
    exact = qvision.solve(problem, "exhaustive").objective
    for method in ("sa", "sqa"):
        sol = qvision.solve(problem, "openjij", method=method, seed=0, num_reads=30)
        assert sol.objective == pytest.approx(exact)
