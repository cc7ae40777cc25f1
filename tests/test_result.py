"""Result and Solution: SampleSet round trips, aggregation, JSON round trip of problems."""

import dimod
import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import BalancedKMeans


def test_sampleset_round_trip_keeps_everything(small_task):
    sol = qvision.solve(small_task.problem(), solver="neal", num_reads=30, seed=4)
    sampleset = sol.result.to_sampleset()
    assert isinstance(sampleset, dimod.SampleSet)
    assert list(sampleset.variables) == sol.program.variables
    np.testing.assert_allclose(sampleset.record.objective, sol.result.objectives)
    np.testing.assert_array_equal(sampleset.record.is_feasible, sol.result.feasible)
    back = qvision.Result.from_sampleset(sampleset, sol.program)
    np.testing.assert_array_equal(back.samples, sol.result.samples)
    np.testing.assert_allclose(back.energies, sol.result.energies)
    assert back.info["solver"] == "neal"


def test_sampleset_with_shuffled_columns_is_reordered(small_task):
    program = small_task.problem().compile()
    rng = np.random.default_rng(0)
    z = rng.integers(0, 2, size=(4, program.num_variables))
    order = rng.permutation(program.num_variables)
    shuffled = dimod.SampleSet.from_samples(
        (z[:, order], [program.variables[i] for i in order]), "BINARY", energy=np.zeros(4))
    result = qvision.Result.from_sampleset(shuffled, program)
    np.testing.assert_array_equal(result.samples, z)


def test_aggregate_merges_duplicates(small_task):
    program = small_task.problem().compile()
    z = np.zeros((5, program.num_variables))
    z[[1, 3], 0] = 1
    result = qvision.Result.from_samples(program, z, multipliers=1.0)
    merged = result.aggregate()
    assert merged.num_samples == 2 and merged.num_reads == 5
    assert sorted(merged.num_occurrences.tolist()) == [2, 3]
    np.testing.assert_allclose(merged.energies, program.energy(merged.samples, 1.0))


def test_json_round_trip_gives_the_same_problem_and_answer(tmp_path, rng):
    problem = BalancedKMeans(rng.normal(size=(8, 3)), (4, 4))
    path = tmp_path / "p.json"
    problem.to_json(path)
    loaded = qvision.load(path)
    np.testing.assert_array_equal(loaded.points, problem.points)
    assert loaded.sizes == problem.sizes
    a = qvision.solve(problem, solver="exhaustive")
    b = qvision.solve(loaded, solver="exhaustive")
    np.testing.assert_array_equal(a.best.labels, b.best.labels)


def test_load_rejects_foreign_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"hello": 1}')
    with pytest.raises(qvision.ValidationError, match="format"):
        qvision.load(path)
    with pytest.raises(qvision.UnknownNameError, match="problem kind"):
        qvision.load('{"format": "qvision-problem", "kind": "nope", "data": {}}')
