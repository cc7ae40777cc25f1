"""Balanced k-means: the compiled program against eq. 7.14 evaluated directly, validation,
the baseline and the task generator."""

import itertools

import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import (
    BalancedKMeans,
    BalancedPartitions,
    align_labels,
    balanced_kmeans,
    clustering_scores,
    generate_clusters,
)


def eq_7_14(points, labels, sizes):
    """Σ_k (1/s_k) Σ_i Σ_j Z_ki Z_kj ‖x_i − x_j‖² with explicit loops over i and j."""
    total = 0.0
    for k, s in enumerate(sizes):
        for i, j in itertools.product(range(len(points)), repeat=2):
            if labels[i] == k and labels[j] == k:
                total += np.sum((points[i] - points[j]) ** 2) / s
    return total


def test_program_objective_is_eq_7_14(rng):
    points = rng.normal(size=(9, 3))
    sizes = (2, 3, 4)
    problem = BalancedKMeans(points, sizes)
    program = problem.compile()
    labelings = [rng.permutation(np.repeat(np.arange(3), sizes)) for _ in range(20)]
    samples = np.stack([problem.encode(l) for l in labelings])
    direct = [eq_7_14(points, l, sizes) for l in labelings]
    np.testing.assert_allclose(program.objective(samples), direct, rtol=1e-10)
    np.testing.assert_allclose([problem.objective_of(l) for l in labelings], direct, rtol=1e-10)
    assert program.is_feasible(samples).all()


def test_variables_are_row_major_vec_z():
    problem = BalancedKMeans(np.zeros((4, 1)) + np.arange(4)[:, None], (2, 2))
    program = problem.compile()
    assert program.variables[:5] == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0)]
    assert program.eq_names == ["point[0]", "point[1]", "point[2]", "point[3]",
                                "cluster[0]", "cluster[1]"]


def test_encode_decode_round_trip_and_infeasible_decode(rng):
    problem = BalancedKMeans(rng.normal(size=(6, 2)), (3, 3))
    labels = np.array([1, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(problem.decode(problem.encode(labels)).labels, labels)
    sample = problem.encode(labels)
    sample[0] = 1  # point 0 now in both clusters
    assert problem.decode(sample).labels[0] == -1


@pytest.mark.parametrize("points, sizes, field", [
    (np.array([[0.0, np.nan], [1, 1]]), (1, 1), "points"),
    (np.array([[0.0, np.inf], [1, 1]]), (1, 1), "points"),
    (np.zeros(6), (3, 3), "points"),
    (np.zeros((0, 2)), (), "points"),
    (np.zeros((6, 2)), (3, 2), "sizes"),
    (np.zeros((6, 2)), (), "sizes"),
    (np.zeros((6, 2)), (6, 0), "sizes"),
    (np.zeros((6, 2)), (2.5, 3.5), "sizes"),
    (np.zeros((6, 2)), 3, "sizes"),
    ([["a", "b"]], (1,), "points"),
])
def test_bad_inputs_raise_errors_naming_the_field_and_the_fix(points, sizes, field):
    with pytest.raises(qvision.ValidationError) as error:
        BalancedKMeans(points, sizes)
    assert isinstance(error.value, ValueError)
    assert error.value.field == field
    assert str(error.value).startswith(field) and error.value.fix


@pytest.mark.parametrize("sizes", [(3, 3), (2, 2, 3), (1, 2, 3), (2, 2, 1, 1), (4,)])
def test_partition_space_lists_each_partition_once(sizes):
    space = BalancedPartitions(sizes)
    labels = np.vstack(list(space.labels(chunk_size=7)))
    assert len(labels) == space.count()
    assert all(tuple(np.bincount(l, minlength=len(sizes))) == sizes for l in labels)
    # Canonical form: relabelling clusters of equal size never yields another listed row.
    canon = {tuple(sorted(tuple(np.flatnonzero(l == k)) for k in range(len(sizes)))) for l in labels}
    assert len(canon) == len(labels)
    brute = {tuple(sorted(tuple(np.flatnonzero(np.array(l) == k)) for k in range(len(sizes))))
             for l in itertools.product(range(len(sizes)), repeat=sum(sizes))
             if tuple(np.bincount(l, minlength=len(sizes))) == sizes}
    assert canon == brute


def test_generated_centres_respect_the_distance_range():
    task = generate_clusters((4, 4, 4, 4), dim=3, d_min=2.0, d_max=3.0, seed=9)
    gaps = np.linalg.norm(task.centres[:, None] - task.centres[None], axis=-1)
    off = gaps[~np.eye(4, dtype=bool)]
    assert off.min() >= 2.0 and off.max() <= 3.0
    assert np.array_equal(np.bincount(task.labels), [4, 4, 4, 4])
    again = generate_clusters((4, 4, 4, 4), dim=3, d_min=2.0, d_max=3.0, seed=9)
    np.testing.assert_array_equal(task.points, again.points)
    with pytest.raises(qvision.ValidationError, match="d_min"):
        generate_clusters((2,) * 6, dim=1, d_min=2.0, d_max=2.1, seed=0, max_tries=50)


def test_baseline_keeps_sizes_and_is_never_better_than_the_optimum():
    for seed in range(5):
        problem = generate_clusters((4, 4, 4), seed=seed).problem()
        fit = balanced_kmeans(problem.points, problem.sizes, seed=seed)
        assert tuple(np.bincount(fit.labels, minlength=3)) == (4, 4, 4)
        assert fit.converged
        exact = qvision.solve(problem, solver="exhaustive").objective
        assert problem.objective_of(fit.labels) >= exact - 1e-9


def test_baseline_solver_reports_its_runs():
    problem = generate_clusters((5, 5), seed=2).problem()
    sol = qvision.solve(problem, solver="balanced-kmeans", n_init=4, seed=0)
    assert sol.result.num_samples == 4 and sol.feasible
    assert sol.info["status"] == "converged"
    assert np.isclose(sol.objective, problem.objective_of(sol.best.labels))


def test_clustering_scores_are_relabelling_invariant(rng):
    truth = rng.permutation(np.repeat(np.arange(3), 5))
    permuted = np.array([2, 0, 1])[truth]
    scores = clustering_scores(permuted, truth)
    assert scores["accuracy"] == 1.0 and scores["adjusted_rand"] == pytest.approx(1.0)
    np.testing.assert_array_equal(align_labels(permuted, truth), truth)
    swapped = truth.copy()
    swapped[[0, 1]] = swapped[[1, 0]]
    if truth[0] != truth[1]:
        assert clustering_scores(swapped, truth)["accuracy"] == 0.0


@pytest.mark.parametrize("sizes, seed", [((2, 2), 0), ((3, 3), 1), ((2, 2, 2), 2), ((1, 2, 3), 3),
                                         ((4, 3), 4), ((2, 2, 1), 5), ((3, 3), 6), ((2, 3), 7)])
def test_kmeans_multiplier_bound_makes_the_feasible_optimum_the_ground_state(sizes, seed):
    from conftest import all_states

    rng = np.random.default_rng(seed)
    # Wild scales and a clumped layout stress the bound more than benign Gaussian blobs.
    points = rng.normal(size=(sum(sizes), 2)) * rng.uniform(0.1, 10, size=(1, 2))
    points[0] += 8.0
    problem = BalancedKMeans(points, sizes)
    program = problem.compile()
    z = all_states(program.num_variables)
    feasible = program.is_feasible(z)
    optimum = program.objective(z[feasible]).min()
    bound = problem.multiplier_bound()
    energy = program.energy(z, bound * (1 + 1e-9))
    assert energy[~feasible].min() > optimum - 1e-9
    # The default is the smaller of this and the generic bound; both are provable.
    default = program.default_multiplier()
    assert default <= bound * (1 + 1e-5)
    assert program.energy(z, default)[~feasible].min() > optimum


def test_kmeans_bound_is_far_tighter_than_the_generic_one_on_larger_tasks():
    problem = generate_clusters((20, 20, 20), seed=0).problem()
    program = problem.compile()
    generic = program.objective(problem._baseline_sample())[0]
    assert problem.multiplier_bound() < generic / 3
    assert program.default_multiplier() == pytest.approx(problem.multiplier_bound(), rel=1e-5)


def test_the_compiled_couplings_and_bound_are_the_formulas_at_any_block_size(monkeypatch):
    import qvision.problems.kmeans.model as model

    rng = np.random.default_rng(4)
    points, sizes = rng.normal(size=(23, 2)), (5, 8, 10)
    d = ((points[:, None] - points[None]) ** 2).sum(-1)
    program = BalancedKMeans(points, sizes).compile()
    dense = program.couplings.toarray()
    for c, size in enumerate(sizes):  # block (c, c) holds 2 d_ij / s_c above the diagonal
        block = dense[c * 23:(c + 1) * 23, c * 23:(c + 1) * 23]
        np.testing.assert_allclose(block, np.triu(2 * d / size, 1), rtol=1e-12)
    assert np.count_nonzero(dense) == sum(23 * 22 // 2 for _ in sizes)
    whole = max(np.sort(d, axis=1)[:, ::-1][:, :s - 1].sum(axis=1).max() / s for s in sizes)
    monkeypatch.setattr(model, "BOUND_BLOCK_ENTRIES", 23 * 3)  # eight blocks of rows
    assert BalancedKMeans(points, sizes).multiplier_bound() == pytest.approx(whole, rel=1e-12)


def test_large_tasks_get_a_greedy_balanced_feasible_point(monkeypatch):
    import qvision.problems.kmeans.model as model
    from qvision.problems.kmeans.baseline import greedy_balanced_labels

    data = generate_clusters((40, 25, 35), seed=5)
    labels = greedy_balanced_labels(data.points, data.sizes, seed=0)
    assert np.bincount(labels, minlength=3).tolist() == [40, 25, 35]
    problem = BalancedKMeans(data.points, data.sizes)
    exact = problem.encode(balanced_kmeans(data.points, data.sizes, seed=0).labels)
    assert np.array_equal(problem.compile().feasible_point, exact)  # 100 points: the exact baseline
    monkeypatch.setattr(model, "EXACT_BASELINE_POINTS", 50)
    program = problem.compile()
    assert np.array_equal(program.feasible_point, problem.encode(labels))
    assert program.is_feasible(program.feasible_point)[0]
