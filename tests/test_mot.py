"""Frame-assignment MOT: the program against eq. 6.3–6.6 evaluated directly, exact optima
against ground truth, the penalty bound against brute force, and validation."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

import qvision
from qvision.problems.mot import FrameAssignmentMOT, synthetic_scenario
from qvision.program.spaces import injection_options


def same_tracks(a, b):
    return sorted(map(tuple, a.tracks)) == sorted(map(tuple, b.tracks))


def test_exact_optimum_on_three_frames_is_the_ground_truth():
    scenario = synthetic_scenario(3, 3, sigma=0.2, max_gap=3, num_tracks=4, seed=0)
    problem = scenario.problem
    sol = qvision.solve(problem, solver="exhaustive")
    assert sol.info["num_states_visited"] == len(injection_options(3, 4)) ** 3 == 73 ** 3
    truth = problem.tracking_from_labels(scenario.true_labels())
    assert same_tracks(sol.best, truth)


@pytest.mark.parametrize("model", ["frame-assignment-mot", "frame-assignment-mot-exclusion"])
@pytest.mark.parametrize("counts", [(2, 0, 3), (1, 2), (0,)])
def test_the_feasible_space_is_every_labelling_encoded_and_nothing_else(model, counts):
    # The space is data (a column per detection and label); encode is the reference.
    data = {"detections_per_frame": list(counts), "similarity": [], "num_tracks": 3}
    problem = qvision.plugins_api.registry.get_problem_class(model).from_dict(data)
    program = problem.compile()
    states = np.vstack(list(program.feasible_space.chunks(7)))
    per_frame = [injection_options(c, problem.num_tracks) for c in counts]
    labels = [np.hstack(rows) for rows in itertools.product(*per_frame)]
    np.testing.assert_array_equal(states, np.atleast_2d(problem.encode(np.array(labels))))
    assert len(states) == program.feasible_space.count() == len(np.unique(states, axis=0))
    assert program.is_feasible(states).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scip_optimum_on_five_frames_is_the_ground_truth(seed):
    pytest.importorskip("pyscipopt")
    scenario = synthetic_scenario(5, 3, sigma=0.2, max_gap=3, num_tracks=4, seed=seed)
    sol = qvision.solve(scenario.problem, solver="scip")
    assert sol.info["status"] == "optimal"
    assert same_tracks(sol.best, scenario.problem.tracking_from_labels(scenario.true_labels()))


def test_energy_of_a_decoded_solution_equals_the_direct_formula(rng):
    scenario = synthetic_scenario(5, 3, sigma=0.6, max_gap=3, seed=4)
    problem = scenario.problem
    program = problem.compile()
    for _ in range(20):
        labels = np.concatenate([rng.permutation(5)[:3] for _ in range(5)])  # 5 = FP
        labels[labels == 4] = -1
        z = problem.encode(labels)
        assert program.is_feasible(z).all()
        tracking = problem.decode(z)
        direct = problem.objective_of(tracking)
        assert program.objective(z)[0] == pytest.approx(direct)
        # The BQM's energy is objective plus zero penalty for any multiplier.
        bqm = program.to_bqm(multipliers=2.5)
        assert bqm.energy(dict(zip(program.variables, z))) == pytest.approx(direct)


def test_correct_solution_energy_at_sigma_point_six():
    """On average over tasks, near the thesis' −38.6 (one task there, many here)."""
    energies = []
    for seed in range(40):
        scenario = synthetic_scenario(5, 3, sigma=0.6, max_gap=3, seed=seed)
        problem = scenario.problem
        energies.append(problem.objective_of(problem.tracking_from_labels(scenario.true_labels())))
    # 54 ordered same-object pairs within the gap, each about E[clip(0.8 + 0.6ε)] ≈ 0.647.
    assert np.mean(energies) == pytest.approx(-54 * 0.647, rel=0.04)


def test_long_interruptions_split_a_track():
    problem = FrameAssignmentMOT([1] * 8, np.zeros((0, 3)), 1, max_gap=2)
    labels = np.array([0, 0, -1, -1, -1, 0, 0, -1])  # frames 0,1 and 5,6 on track 0
    tracking = problem.tracking_from_labels(labels)
    assert tracking.tracks == [[(0, 0), (1, 0)], [(5, 0), (6, 0)]]
    assert len(tracking.false_positives) == 4


@pytest.mark.parametrize("counts, tracks, gap, seed", [
    ((2, 2), 2, 1, 0), ((1, 2, 1), 2, 2, 1), ((2, 1, 2), 1, 2, 2), ((2, 2), 2, 1, 3)])
def test_multiplier_bound_makes_the_feasible_optimum_the_ground_state(counts, tracks, gap, seed):
    rng = np.random.default_rng(seed)
    n = sum(counts)
    frame_of = np.repeat(np.arange(len(counts)), counts)
    a, b = np.triu_indices(n, 1)
    keep = (frame_of[a] != frame_of[b])
    sim = np.column_stack([a[keep], b[keep], rng.uniform(-1, 1, keep.sum())])
    problem = FrameAssignmentMOT(counts, sim, tracks, max_gap=gap, beta=rng.uniform(-0.5, 0.2))
    program = problem.compile()
    exact = qvision.solve(problem, solver="exhaustive").objective
    lam = program.default_multiplier()
    ground = qvision.solve(program, solver="exhaustive", use_structure=False, multipliers=lam,
                           num_samples=1)
    assert ground.result.feasible[0]
    assert ground.result.energies[0] == pytest.approx(exact)


def test_similarity_forms_agree():
    scenario = synthetic_scenario(4, 2, sigma=0.3, seed=1)
    p = scenario.problem
    triples = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    n = p.num_detections
    upper = sp.coo_matrix((p.pair_score, (p.pair_a, p.pair_b)), shape=(n, n))
    symmetric = (upper + upper.T).toarray()
    for form in (triples, upper, symmetric, triples[:, [1, 0, 2]]):
        q = FrameAssignmentMOT(p.counts, form, p.num_tracks, max_gap=p.max_gap)
        np.testing.assert_allclose(q.compile().couplings.toarray(), p.compile().couplings.toarray())


@pytest.mark.parametrize("kwargs, field", [
    ({"similarity": [[0, 1, np.nan]]}, "similarity"),
    ({"similarity": [[0, 9, 0.5]]}, "similarity"),
    ({"similarity": [[0, 1, 1.5]]}, "similarity"),
    ({"similarity": [[0, 2, 0.5], [2, 0, 0.1]]}, "similarity"),
    ({"detections_per_frame": [2, -1]}, "detections_per_frame"),
    ({"detections_per_frame": []}, "detections_per_frame"),
    ({"num_tracks": 0}, "num_tracks"),
    ({"max_gap": 0}, "max_gap"),
    ({"beta": np.inf}, "beta"),
])
def test_bad_inputs_raise_qvision_errors(kwargs, field):
    args = {"detections_per_frame": [2, 2], "similarity": [[0, 2, 0.5]], "num_tracks": 2}
    args.update(kwargs)
    with pytest.raises(qvision.ValidationError) as error:
        FrameAssignmentMOT(args.pop("detections_per_frame"), args.pop("similarity"),
                           args.pop("num_tracks"), **args)
    assert error.value.field == field


def test_pairs_within_a_frame_are_rejected_and_scores_can_be_allowed():
    with pytest.raises(qvision.ValidationError, match="same frame"):
        FrameAssignmentMOT([2, 2], [[0, 1, 0.5]], 2)
    problem = FrameAssignmentMOT([2, 2], [[0, 2, 3.0]], 2, allow_any_scores=True)
    assert problem.pair_score[0] == 3.0


def test_json_round_trip(tmp_path):
    problem = synthetic_scenario(3, 2, seed=3).problem
    path = tmp_path / "mot.json"
    problem.to_json(path)
    again = qvision.load(path)
    a = qvision.solve(problem, solver="exhaustive")
    b = qvision.solve(again, solver="exhaustive")
    assert same_tracks(a.best, b.best) and a.objective == pytest.approx(b.objective)
