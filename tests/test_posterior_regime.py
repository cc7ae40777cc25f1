"""Posteriors a user can trust at the defaults: boltzmann draws its reads at the posterior's
temperature, and says when a sample is too thin or too cold to carry one."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import qvision
from qvision.bench import load_spec, run_bench
from qvision.problems.kmeans import BalancedKMeans, generate_clusters


def task(seed):
    """Balanced k-means 15/3/2 (15 points, 3 clusters of 5, 2 dimensions)."""
    generated = generate_clusters((5, 5, 5), 2, seed=seed)
    return BalancedKMeans(generated.points, [5, 5, 5])


def exact_map(problem):
    """The exact posterior's MAP solution (its canonical key) and probability, by enumeration
    of all 126,126 balanced partitions at the posterior's temperature."""
    exact = qvision.solve(problem, solver="exhaustive", num_samples=5,
                          temperature=problem.posterior_temperature(1.0), post=["boltzmann"])
    return problem.canonical(exact.posterior.samples[:1])[0], exact.posterior.map_probability


def probability_of(posterior, problem, key):
    hits = np.flatnonzero(np.all(problem.canonical(posterior.samples) == key, axis=1))
    return float(posterior.probabilities[hits[0]]) if len(hits) else 0.0


@pytest.mark.slow
@pytest.mark.parametrize("solver, tasks", [("neal", 15), ("sqa", 4)])
def test_sampler_posteriors_at_the_defaults_match_the_exact_ones(solver, tasks):
    """Fresh seeds (7100 on), never used to choose a setting; benchmarks/posteriors.py runs
    15 tasks of each sampler."""
    gaps = []
    for seed in range(7100, 7100 + tasks):
        problem = task(seed)
        key, p_exact = exact_map(problem)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solution = qvision.solve(problem, solver=solver, seed=seed, post=["boltzmann"])
        assert solution.posterior.info["regime"] == "sampling"
        gaps.append(abs(probability_of(solution.posterior, problem, key) - p_exact))
    assert np.mean(gaps) <= 0.05, gaps


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_the_sampling_draw_keeps_the_optimum_and_its_missed_mass_is_the_real_one(seed):
    problem = task(seed)
    key, p_exact = exact_map(problem)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solution = qvision.solve(problem, solver="neal", seed=1, post=["boltzmann"])
    posterior = solution.posterior
    assert posterior.info["drawn_beta"] == pytest.approx(1 / problem.posterior_temperature(1.0))
    assert posterior.info["feasible_reads"] >= 1000
    assert solution.result.num_reads == 100 + 2000  # the solve's own reads stay, with the draw's
    assert np.all(problem.canonical(solution.best_sample[None])[0] == key)  # the optimum is kept
    p_sampled = probability_of(posterior, problem, key)
    assert p_sampled == pytest.approx(p_exact, abs=0.05)
    # The normaliser misses what the sample missed: p_sampled = p_exact / (1 - missed).
    actually_missed = 1 - p_exact / p_sampled
    assert posterior.info["missed_mass"] == pytest.approx(actually_missed, abs=0.05)
    assert posterior.reliable == (posterior.info["missed_mass"] <= 0.05)
    report = solution.reports()["boltzmann"]
    assert report["reliable"] is posterior.reliable and report["regime"] == "sampling"


def test_a_thin_sample_says_it_is_unreliable_and_maxset_claims_nothing():
    problem = task(12)
    with pytest.warns(UserWarning, match="unreliable.*too few"):
        solution = qvision.solve(problem, solver="neal", seed=0, num_reads=10, post=["boltzmann", "maxset"],
                                 post_params={"maxset": {"p_min": 0.5, "max_rounds": 0}})
    assert not solution.posterior.reliable and solution.posterior.info["feasible_reads"] <= 20
    assert solution.maxset.reached is False and solution.maxset.reliable is False
    assert solution.reports()["boltzmann"]["reliable"] is False


def test_cold_reads_and_an_optimisers_reads_are_flagged():
    problem = task(13)
    with pytest.warns(UserWarning, match="colder than the posterior"):
        cold = qvision.solve(problem, solver="neal", seed=0, post=["boltzmann"],
                             post_params={"boltzmann": {"regime": "as-solved"}})
    assert not cold.posterior.reliable and cold.posterior.info["drawn_beta"] > 1.5 * 0.25
    with pytest.warns(UserWarning, match="optimiser"):
        tabu = qvision.solve(problem, solver="tabu", seed=0, post=["boltzmann"])
    assert not tabu.posterior.reliable


def test_an_exact_posterior_is_reliable_without_a_draw():
    problem = task(14)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no unreliability warning
        solution = qvision.solve(problem, solver="exhaustive", num_samples=50, temperature=4.0,
                                 post=["boltzmann"])
    assert solution.posterior.reliable and solution.posterior.info["regime"] == "exact"
    assert solution.result.num_reads == 50


def test_cli_and_bench_rows_carry_reliable_false(tmp_path):
    problem = task(15)
    path = tmp_path / "p.json"
    problem.to_json(path)
    done = subprocess.run([sys.executable, "-m", "qvision.cli", "solve", str(path), "--solver", "neal",
                           "--param", "num_reads=10", "--param", "seed=0", "--post", "boltzmann", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["post"]["boltzmann"]["reliable"] is False
    assert "unreliable" in done.stderr and "Traceback" not in done.stderr
    spec = tmp_path / "spec.toml"
    spec.write_text('[[problems]]\nkind = "balanced-kmeans"\ngrid = { points = [9] }\n'
                    '[[solvers]]\nname = "neal"\nparams = { num_reads = 10, seed = 0 }\npost = ["boltzmann"]\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = run_bench(load_spec(spec), workers=0, progress=False)
    assert rows[0]["boltzmann_reliable"] is False and "boltzmann_missed_mass" in rows[0]
