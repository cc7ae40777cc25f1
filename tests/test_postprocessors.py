"""Post-processors: the posterior against a direct computation, calibration, Lagrangian
tuning against a too-small fixed multiplier, and MaxsetSearch's guarantees."""

import itertools

import numpy as np
import pytest
from scipy.special import logsumexp

import qvision
from qvision.problems.kmeans import align_labels, generate_clusters
from qvision.problems.mot import synthetic_scenario


def direct_posterior(points, sizes, sigma):
    """p(Z|X) ∝ exp(−Σ_k Σ_{i∈k} ‖x_i − x̄_k‖² / 2σ²) over partitions, by brute force."""
    k, n = len(sizes), len(points)
    energies = {}
    for labels in itertools.product(range(k), repeat=n):
        if tuple(np.bincount(labels, minlength=k)) != tuple(sizes):
            continue
        key = frozenset(frozenset(np.flatnonzero(np.array(labels) == c)) for c in range(k))
        energy = sum(((points[list(c)] - points[list(c)].mean(0)) ** 2).sum() for c in key) / (2 * sigma**2)
        energies[key] = energy
    keys = list(energies)
    e = np.array([energies[key] for key in keys])
    return dict(zip(keys, np.exp(-e - logsumexp(-e))))


def key_of(problem, sample):
    labels = problem.labels_of(sample)[0]
    return frozenset(frozenset(np.flatnonzero(labels == c)) for c in range(problem.num_clusters))


@pytest.mark.parametrize("sigma", [0.7, 1.0, 2.0])
def test_exhaustive_posterior_equals_the_direct_computation(sigma):
    task = generate_clusters((3, 3), seed=2)
    problem = task.problem()
    direct = direct_posterior(task.points, (3, 3), sigma)
    sol = qvision.solve(problem, solver="exhaustive", num_samples=50, post=["boltzmann"],
                        post_params={"boltzmann": {"sigma": sigma}})
    posterior = sol.posterior
    assert posterior.exact and len(posterior.samples) == len(direct) == 10
    for sample, p in zip(posterior.samples, posterior.probabilities):
        assert p == pytest.approx(direct[key_of(problem, sample)], rel=1e-9)
    assert posterior.probabilities.sum() == pytest.approx(1.0)
    assert sol.probability == pytest.approx(max(direct.values()))
    answers = [(a.labels, p) for a, p in sol.alternatives()]
    assert [p for _, p in answers] == sorted((p for _, p in answers), reverse=True)


def test_sampled_posterior_is_the_direct_one_renormalised_over_what_was_sampled():
    task = generate_clusters((3, 3), seed=5)
    problem = task.problem()
    direct = direct_posterior(task.points, (3, 3), 1.0)
    sol = qvision.solve(problem, solver="neal", num_reads=300, seed=0, post=["boltzmann"])
    posterior = sol.posterior
    assert not posterior.exact
    keys = [key_of(problem, s) for s in posterior.samples]
    assert len(set(keys)) == len(keys)  # relabelled duplicates were merged
    mass = sum(direct[k] for k in keys)
    np.testing.assert_allclose(posterior.probabilities, [direct[k] / mass for k in keys], rtol=1e-9)


def test_marginals_are_the_posterior_mass_agreeing_with_the_map_cluster():
    task = generate_clusters((3, 3, 3), seed=1)
    problem = task.problem()
    sol = qvision.solve(problem, solver="exhaustive", num_samples=280, post=["boltzmann"])
    posterior = sol.posterior
    labels = problem.labels_of(posterior.samples)
    aligned = np.stack([align_labels(l, labels[0], 3) for l in labels])
    expected = [(posterior.probabilities * (aligned[:, i] == labels[0, i])).sum() for i in range(9)]
    np.testing.assert_allclose(posterior.marginals, expected)
    assert np.all(posterior.marginals <= posterior.probabilities.sum() + 1e-12)


def test_exhaustive_posterior_is_calibrated_when_the_data_follow_its_model():
    """Centres free to fall anywhere near each other (d_min = 0) is the model's flat prior on
    the means; constraining them apart (the default d_min = 2) makes it underconfident."""
    probabilities, correct = [], []
    for seed in range(120):
        task = generate_clusters((3, 3, 3), d_min=0.0, d_max=4.0, seed=seed)
        sol = qvision.solve(task.problem(), solver="exhaustive", num_samples=1, post=["boltzmann"])
        probabilities.append(sol.probability)
        correct.append(np.array_equal(align_labels(sol.best.labels, task.labels, 3), task.labels))
    assert abs(np.mean(probabilities) - np.mean(correct)) < 0.1
    # Higher confidence is more often right.
    order = np.argsort(probabilities)
    low, high = np.array(correct)[order[:40]].mean(), np.array(correct)[order[-40:]].mean()
    assert high > low


def test_lagrange_makes_the_best_sample_feasible_where_a_small_fixed_multiplier_does_not():
    scenario = synthetic_scenario(5, 3, sigma=0.2, max_gap=3, seed=3)
    problem = scenario.problem
    fixed = qvision.solve(problem, solver="neal", num_reads=200, seed=0, multipliers=0.5)
    assert not fixed.result.aggregate().feasible[0]
    tuned = qvision.solve(problem, solver="neal", num_reads=200, seed=0, post=["lagrange"],
                          post_params={"lagrange": {"base": 0.5}})
    report = tuned.lagrange
    assert report["converged"] and report["history"][-1]["best_feasible"]
    assert tuned.result.aggregate().feasible[0]
    assert len(report["multipliers"]) == len(tuned.program.penalty_rows)
    exact = qvision.solve(problem, solver="scip").objective if qvision.get_solver("scip").is_available() else None
    if exact is not None:
        assert tuned.objective == pytest.approx(exact)


def test_lagrange_kmeans_start_from_a_feasible_solution():
    problem = generate_clusters((4, 4, 4), seed=0).problem()
    sol = qvision.solve(problem, solver="neal", num_reads=200, seed=1, post=["lagrange"],
                        post_params={"lagrange": {"start": "feasible", "base": 0.1}})
    assert sol.lagrange["converged"]
    assert sol.objective == pytest.approx(qvision.solve(problem, solver="exhaustive").objective)


def test_boltzmann_resample_adds_the_alternatives_of_a_run_stopping_at_the_posterior_temperature():
    problem = generate_clusters((5, 5, 5), seed=3).problem()
    exact = qvision.solve(problem, "exhaustive", num_samples=300, temperature=4.0,
                          post=["boltzmann"])
    common = dict(num_reads=2000, num_sweeps=30, seed=0)
    as_solved = {"regime": "as-solved"}  # the reads of the solve itself, no sampling draw
    plain = qvision.solve(problem, "neal", **common, post=["boltzmann"], post_params={"boltzmann": as_solved})
    resampled = qvision.solve(problem, "neal", **common, post=["boltzmann"],
                              post_params={"boltzmann": {**as_solved, "resample": True, "resample_factor": 2}})
    temperature = problem.posterior_temperature(1.0)
    assert resampled.info["resampled_beta_range"][1] == pytest.approx(1 / temperature)
    assert resampled.result.num_reads == plain.result.num_reads * 3
    # The same MAP solution, now weighed against more of the alternatives that exist.
    assert resampled.objective == pytest.approx(plain.objective)
    assert plain.objective == pytest.approx(exact.objective)
    more, fewer = resampled.posterior, plain.posterior
    assert len(more.samples) > len(fewer.samples)
    assert more.probabilities.sum() == pytest.approx(1.0)
    assert exact.probability <= more.map_probability < fewer.map_probability
    with pytest.raises(qvision.ValidationError, match="temperature schedule"):
        qvision.solve(problem, "tabu", seed=0, post=["boltzmann"],
                      post_params={"boltzmann": {"resample": True}})


def test_lagrange_uses_the_first_solve_and_counts_every_sampler_run(monkeypatch):
    """The solve before lagrange is its first iteration: the sampler runs once per
    iteration and never again for the converged answer."""
    neal = qvision.get_solver("neal")
    runs = []
    original = neal.run
    monkeypatch.setattr(neal, "run", lambda self, bqm, **p: runs.append(1) or original(self, bqm, **p))
    problem = generate_clusters((6, 6, 6), seed=2).problem()
    sol = qvision.solve(problem, solver="neal", num_reads=100, seed=0, post=["lagrange"])
    report = sol.lagrange
    assert report["reused_first_solve"] and report["converged"]
    assert len(runs) == report["solver_calls"] == report["iterations"]
    assert sol.result.info["multipliers"] == pytest.approx(report["multipliers"])
    # With explicit multipliers the first solve is not lagrange's start: one run more.
    runs.clear()
    again = qvision.solve(problem, solver="neal", num_reads=100, seed=0, multipliers=3.0,
                          post=["lagrange"])
    assert not again.lagrange["reused_first_solve"]
    assert len(runs) == again.lagrange["solver_calls"] + 1
    exact = qvision.solve(problem, solver="balanced-kmeans", n_init=20, seed=0).objective
    assert sol.objective <= exact * 1.01


@pytest.mark.slow
@pytest.mark.parametrize("solver, params", [("exhaustive", {"num_samples": 400}),
                                            ("neal", {"seed": 0, "num_reads": 6000, "multipliers": 8.0})])
def test_maxset_reaches_p_min_and_its_points_agree_across_the_solutions_used(solver, params):
    problem = generate_clusters((5, 5, 5), seed=3).problem()
    sol = qvision.solve(problem, solver=solver, **params, post=["boltzmann", "maxset"],
                        post_params={"maxset": {"p_min": 0.9}})
    found, posterior = sol.maxset, sol.posterior
    assert found.reached and found.probability >= 0.9 and posterior.reliable
    assert found.probability == pytest.approx(posterior.probabilities[:found.steps].sum())
    map_labels = problem.labels_of(posterior.samples[0])[0]
    np.testing.assert_array_equal(found.answer, map_labels[found.items])
    for sample in posterior.samples[:found.steps]:
        labels = problem.labels_of(sample)[0]
        # Some relabelling maps this solution onto the maxset on every retained point.
        pairs = set(zip(labels[found.items].tolist(), found.answer.tolist()))
        assert len(pairs) == len({a for a, _ in pairs}) == len({b for _, b in pairs})


def test_post_processor_errors_are_clear():
    problem = generate_clusters((2, 2), seed=0).problem()
    with pytest.raises(qvision.QvisionError, match="boltzmann"):
        qvision.solve(problem, "exhaustive", post=["maxset"])
    with pytest.raises(qvision.ValidationError, match="multipliers"):
        qvision.solve(problem, solver="balanced-kmeans", post=["lagrange"])
    with pytest.raises(qvision.UnknownParameterError, match="did you mean 'p_min'"):
        qvision.solve(problem, "exhaustive", post=["boltzmann", "maxset"],
                      post_params={"maxset": {"pmin": 1}})
    with pytest.raises(qvision.ParameterError, match="p_min.*< 1"):
        qvision.solve(problem, "exhaustive", post=["boltzmann", "maxset"],
                      post_params={"maxset": {"p_min": 1}})
    plain = qvision.solve(problem, "exhaustive")
    with pytest.raises(qvision.MissingExtraError, match="post-processor 'boltzmann'"):
        plain.posterior
    assert not hasattr(plain, "maxset") and not hasattr(plain, "no_such_accessor")


def test_exhaustive_at_the_posterior_temperature_reuses_its_partition_function():
    problem = generate_clusters((3, 3, 3), seed=4).problem()
    again = qvision.solve(problem, solver="exhaustive", num_samples=50, post=["boltzmann"])
    reused = qvision.solve(problem, solver="exhaustive", num_samples=50, temperature=4.0,
                           post=["boltzmann"])
    np.testing.assert_allclose(reused.posterior.probabilities, again.posterior.probabilities)
    assert reused.posterior.log_partition == pytest.approx(again.posterior.log_partition)


class OneOfFour(qvision.Problem):
    """The contract and nothing else: pick one of four costs (no posterior or move hooks)."""

    kind = "test-one-of-four"

    def __init__(self, costs):
        self.costs = np.asarray(costs, dtype=float)

    def compile(self):
        return qvision.BinaryProgram(range(4), linear=self.costs, eq_matrix=[[1, 1, 1, 1]], eq_rhs=[1])

    def decode(self, sample):
        return int(np.argmax(sample))

    def to_dict(self):
        return {"costs": self.costs.tolist()}

    @classmethod
    def from_dict(cls, data):
        return cls(data["costs"])


def test_a_problem_with_only_the_contract_gets_the_plugins_defaults():
    costs = [0.3, 0.0, 1.2, 0.5]
    sol = qvision.solve(OneOfFour(costs), solver="exhaustive", num_samples=4,
                        post=["boltzmann", "maxset"], post_params={"boltzmann": {"sigma": 0.5},
                                                                    "maxset": {"p_min": 0.9}})
    direct = np.exp(-np.asarray(costs) / 0.5)  # T = sigma without posterior_temperature
    direct /= direct.sum()
    assert sol.best == 1 and sol.probability == pytest.approx(direct[1])
    np.testing.assert_allclose(sorted(sol.posterior.probabilities), sorted(direct))
    # Per variable, the mass agreeing with the MAP sample's value (no agreement hook).
    by_answer = {int(np.argmax(s)): p for s, p in zip(sol.posterior.samples, sol.posterior.probabilities)}
    expected = [direct[1] + sum(by_answer[a] for a in (0, 2, 3) if a != k) if k != 1 else direct[1]
                for k in range(4)]
    np.testing.assert_allclose(sol.posterior.marginals, expected)
    with pytest.raises(qvision.UnsupportedProblemError, match="feasible_chains"):
        qvision.solve(OneOfFour(costs), solver="feasible-anneal")


def test_the_problem_contract_is_small():
    public = {name for name in vars(qvision.Problem) if not name.startswith("_")}
    assert public == {"compile", "decode", "to_dict", "from_dict", "size_estimate", "generate",
                      "has_generator", "answer_to_dict", "to_json"}
