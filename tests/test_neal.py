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
    # The reads are counted once: on their polished outcomes.
    assert polished.result.num_reads == rough.result.num_reads
    np.testing.assert_array_equal(result.num_occurrences[40:], rough.result.num_occurrences)
    if rough.objective is not None:
        assert polished.objective <= rough.objective + 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_default_multipliers_reach_the_exact_optimum_below_the_provable_bound(seed):
    problem = generate_clusters((5, 5, 5), seed=seed).problem()
    exact = qvision.solve(problem, "exhaustive").objective
    sampled = qvision.solve(problem, "neal", seed=seed)
    assert sampled.objective == pytest.approx(exact)
    history = sampled.info["multiplier_history"]
    assert sampled.info["multiplier_rounds"] == len(history) >= 1
    found = [h["best_objective"] for h in history if h["best_objective"] is not None]
    assert sampled.objective == pytest.approx(min(found))  # the best round is the answer
    assert max(np.atleast_1d(sampled.info["multipliers"])) < sampled.program.default_multiplier()
    provable = qvision.solve(problem, "neal", seed=seed, multipliers="provable")
    assert provable.info["multipliers"] == pytest.approx(provable.program.default_multiplier())
    assert "multiplier_history" not in provable.info


def test_auto_multipliers_rise_until_the_lowest_energy_sample_is_feasible():
    from qvision.solving.multipliers import GROWTH

    problem = generate_clusters((6, 6, 6), seed=4).problem()
    sampled = qvision.solve(problem, "neal", num_reads=20, num_sweeps=200, seed=0)
    history = sampled.info["multiplier_history"]
    for before, after in zip(history, history[1:]):
        assert not before["lowest_energy_feasible"]
        assert after["max"] == pytest.approx(before["max"] * GROWTH)
    assert history[-1]["lowest_energy_feasible"] or len(history) == 6


@pytest.mark.slow
def test_an_estimate_far_too_small_still_ends_at_the_provable_bound_and_is_feasible():
    from qvision.problems.mot import synthetic_scenario
    from qvision.solving.multipliers import MAX_ROUNDS

    # The tracking problem's feasible point (every detection a false positive) implies
    # multipliers near zero, far below what holds the rows.
    problem = synthetic_scenario(10, 3, sigma=0.6, seed=2).problem
    sampled = qvision.solve(problem, "neal", seed=2)
    history = sampled.info["multiplier_history"]
    assert history[0]["max"] < 0.1 * sampled.program.default_multiplier()
    if len(history) == MAX_ROUNDS:
        assert history[-1]["max"] == pytest.approx(sampled.program.default_multiplier())
    assert sampled.feasible
    exact = qvision.solve(problem, "scip").objective
    provable = qvision.solve(problem, "neal", seed=2, multipliers="provable").objective
    assert exact - 1e-9 <= sampled.objective <= provable + 1e-9


def test_schedule_cold_end_is_capped_by_the_objective_scale():
    """dwave-samplers' cold end follows the smallest field; a near-zero coupling of the
    objective makes it absurd, and the logical cap takes over."""
    import math

    from dwave.samplers.sa.sampler import default_beta_range

    from qvision.plugins_api.annealing import logical_beta_range
    from qvision.problems.kmeans import generate_clusters

    q = np.zeros((6, 6))
    q[0, 1], q[2, 3], q[4, 5], q[1, 2] = 1.0, -2.0, 1.5, 1e-6
    program = qvision.BinaryProgram(range(6), q, [0.5, -1.0, 0.3, 0.0, -0.7, 0.2])
    bqm = program.to_bqm()
    hot, cold = default_beta_range(bqm)
    ours = logical_beta_range(program, bqm)
    scale = np.abs(np.r_[program.couplings.data, program.linear])
    expected = math.log(100) / np.quantile(scale[scale > 1e-12], 0.1)
    assert ours[0] == pytest.approx(hot)
    assert ours[1] == pytest.approx(min(cold, expected)) and ours[1] < cold
    # Balanced k-means: the cap lies above the sampler's own end, which is kept.
    kmeans = generate_clusters((6, 6, 6), seed=0).problem().compile()
    kbqm = kmeans.to_bqm(5.0)
    np.testing.assert_allclose(logical_beta_range(kmeans, kbqm), default_beta_range(kbqm))
    # And the solve pipeline hands it to the sampler when no beta_range is given.
    sol = qvision.solve(program, "neal", num_reads=10, num_sweeps=10, seed=0)
    assert sol.info["beta_range"] == pytest.approx(ours)
