"""Lane assignment (thesis ch. 2): maps, the generator, the HMM family, Viterbi, posteriors,
actions and the ``qvision lanes`` command."""

import itertools
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import qvision
from qvision.errors import ValidationError
from qvision.posterior import Posterior
from qvision.problems.lanes.actions import (
    extract_actions,
    likely_sequences,
    ordered_sequence,
)
from qvision.problems.lanes.decoding import (
    best_paths,
    forward_backward,
    log_partition,
    viterbi,
)
from qvision.problems.lanes.generator import ACTIONS, drive, drive_many, urban_map
from qvision.problems.lanes.lanemap import LaneMap, read_map, write_map
from qvision.problems.lanes.model import LaneAssignment

WORLD = urban_map()


def _square():
    """Two parallel lanes of two segments each, b left of a, d left of c."""
    segments = {"a": ([[0, 0], [10, 0]], "straight"), "c": ([[10, 0], [20, 0]], "straight"),
                "b": ([[0, 3.5], [10, 3.5]], "straight"), "d": ([[10, 3.5], [20, 3.5]], "straight"),
                "x": ([[50, 50], [60, 50]], "left")}
    return LaneMap(segments, [("a", "c"), ("b", "d")], [("a", "b", "left"), ("c", "d", "left")])


def test_lane_maps_refuse_what_cannot_be_a_map():
    good = {"a": ([[0, 0], [1, 0]], "straight"), "b": ([[1, 0], [2, 0]], "straight")}
    cases = [({**good, "z": ([[0, 0], [0, 0]], "straight")}, [], [], "zero length"),
             (good, [("a", "q")], [], "dangling"),
             (good, [], [("a", "b", "up")], "side"),
             ({**good, "z": ([[0, np.nan], [1, 0]], "straight")}, [], [], "NaN"),
             ({**good, "z": ([[0, 0], [1, 0]], "u-turn")}, [], [], "turn"),
             (good, [("a", "a")], [], "itself"),
             ({}, [], [], "empty")]
    for segments, successors, neighbours, words in cases:
        with pytest.raises(ValidationError, match=words):
            LaneMap(segments, successors, neighbours)


def test_map_files_round_trip(tmp_path):
    path = write_map(tmp_path / "map.json", WORLD.lane_map)
    again = read_map(path)
    assert again.ids == WORLD.lane_map.ids
    assert set(again.graph.edges(data="relation")) == set(WORLD.lane_map.graph.edges(data="relation"))
    (tmp_path / "bad.json").write_text("{")
    for bad in (tmp_path / "bad.json", tmp_path / "missing.json", tmp_path):
        with pytest.raises(ValidationError, match="map"):
            read_map(bad)


def test_projection_against_a_loop_over_pieces():
    rng = np.random.default_rng(0)
    points = rng.uniform(-20, 220, (30, 2))
    lane_map = WORLD.lane_map
    distance, lateral, arc = lane_map.project(points)
    near, _, _ = lane_map.project(points, within=5.0)
    for i, point in enumerate(points):
        for k, sid in enumerate(lane_map.ids):
            line = lane_map.graph.nodes[sid]["polyline"]
            best = min(np.linalg.norm(point - (a + np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0, 1) * (b - a)))
                       for a, b in zip(line[:-1], line[1:]))
            assert distance[i, k] == pytest.approx(best, abs=1e-9)
            assert abs(lateral[i, k]) == pytest.approx(best, abs=1e-9)
            if best <= 5.0:
                assert near[i, k] == pytest.approx(best, abs=1e-9)
    left_of_a = _square().project([[5, 1]])[1][0, 0]
    assert left_of_a == pytest.approx(1.0)   # positive: left of the driving direction


def test_transitions_follow_the_thesis_weights():
    problem = LaneAssignment(_square(), [[5, 0.2], [15, 3.3]], alpha=0.001)
    A = problem.transitions.toarray()
    i = problem.lane_map.index
    assert A[i["a"], i["c"]] == 1.0 and A[i["c"], i["a"]] == 0.5
    assert A[i["a"], i["b"]] == 0.3 and A[i["b"], i["a"]] == 0.3
    assert A[i["a"], i["d"]] == 0.3           # a neighbour's successor: a lane change at the boundary
    assert A[i["a"], i["a"]] == 1.0 and A[i["a"], i["x"]] == 0.0   # unconnected: alpha, in the costs
    far = LaneAssignment(_square(), [[5, 0.2], [55, 50.5]])
    assert far.pair_cost.max() == pytest.approx(-math.log(0.001))


def test_bad_trajectories_and_settings_get_one_clear_error():
    lane_map = _square()
    cases = [((np.zeros((0, 2)),), {}, "positions"), (([[1, 0], [np.nan, 0]],), {}, "sample 1"),
             (([[5, 0], [5, 40]],), {}, "off the map"), (([[5, 0]],), {"alpha": 0}, "alpha"),
             (([[5, 0]],), {"alpha": 1.5}, "alpha"), (([[5, 0]],), {"sigma": -1}, "sigma"),
             (([[5, 0]],), {"gate": 0}, "gate"), (([[5, 0]],), {"weights": {"stay": -1}}, "weights"),
             (([[5, 0, 1]],), {}, "positions"), (([["x", 0]],), {}, "numbers"),
             (([[5, 0], [5]],), {}, "numbers")]
    for args, kwargs, words in cases:
        with pytest.raises(ValidationError, match=words):
            LaneAssignment(lane_map, *args, **kwargs)
    single = LaneAssignment(lane_map, [[5, 0.4]])   # one sample: no transitions, still a path
    assert single.decode(single.encode(viterbi(single)[0])).segments == ["a"]
    with pytest.raises(ValidationError, match="numbers"):
        LaneMap({"a": ([["p", 0], [1, 0]], "straight")})


def test_qubo_optimum_equals_viterbi_on_a_hundred_trajectories():
    """90 short trajectories solved by exhaustive enumeration and 10 of 50 samples by SCIP:
    the optimum of the compiled program is Viterbi's path, and its cost Viterbi's."""
    short = drive_many(WORLD, 90, seed=2024, steps=7)
    for trajectory in short:
        problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
        choice, cost = viterbi(problem)
        solution = qvision.solve(problem, solver="exhaustive")
        assert solution.objective == pytest.approx(cost, abs=1e-9)
        assert np.array_equal(problem.choices(solution.best_sample)[0], choice) or \
            problem.compile().objective(solution.best_sample)[0] == pytest.approx(cost, abs=1e-9)
    pytest.importorskip("pyscipopt")
    for trajectory in drive_many(WORLD, 10, seed=2025, steps=50):
        problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
        choice, cost = viterbi(problem)
        solution = qvision.solve(problem, solver="scip")
        assert solution.objective == pytest.approx(cost, rel=1e-6)
        assert np.array_equal(problem.choices(solution.best_sample)[0], choice)


def test_boltzmann_after_exhaustive_reproduces_forward_backward():
    for trajectory in drive_many(WORLD, 5, seed=31, steps=7):
        problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
        total = int(np.prod(problem.counts))
        solution = qvision.solve(problem, solver="exhaustive", num_samples=total, post="boltzmann")
        posterior = solution.extra_of_type(Posterior)
        gamma, log_z = forward_backward(problem)
        assert posterior.exact and posterior.log_partition == pytest.approx(log_z, abs=1e-9)
        assert posterior.probabilities.sum() == pytest.approx(1.0, abs=1e-9)
        choice = problem.choices(posterior.samples)
        for t in range(problem.num_steps):
            marginal = np.bincount(choice[:, t], weights=posterior.probabilities, minlength=problem.counts[t])
            np.testing.assert_allclose(marginal, gamma[t], atol=1e-6)
        map_marginal = [gamma[t][choice[0, t]] for t in range(problem.num_steps)]
        np.testing.assert_allclose(posterior.marginals, map_marginal, atol=1e-6)


def test_list_viterbi_gives_the_best_paths_in_order():
    """The N best paths and costs equal a plain enumeration's N lowest, and their posterior
    (viterbi then boltzmann, exact by the forward algorithm) equals exhaustive's."""
    trajectory = drive(WORLD, np.random.default_rng(5), steps=6)
    problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
    program = problem.compile()
    paths = np.array(list(itertools.product(*[range(k) for k in problem.counts])))
    costs = np.sort(program.objective(problem.encode(paths)))
    choice, found = best_paths(problem, 12)
    np.testing.assert_allclose(found, costs[:12], atol=1e-9)
    np.testing.assert_allclose(program.objective(problem.encode(choice)), found, atol=1e-9)
    assert log_partition(problem) == pytest.approx(float(np.log(np.exp(-costs).sum())), abs=1e-9)
    by_viterbi = qvision.solve(problem, solver="viterbi", paths=5, post="boltzmann").extra_of_type(Posterior)
    by_enumeration = qvision.solve(problem, solver="exhaustive", num_samples=5, post="boltzmann").extra_of_type(Posterior)
    np.testing.assert_allclose(by_viterbi.probabilities, by_enumeration.probabilities, atol=1e-9)


@pytest.mark.slow
def test_neal_finds_viterbis_path_on_fifty_step_trajectories():
    hits = 0
    trajectories = drive_many(WORLD, 20, seed=4040, steps=50)
    for trajectory in trajectories:
        problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
        solution = qvision.solve(problem, solver="neal", seed=1)
        hits += solution.best_sample is not None and np.array_equal(
            problem.choices(solution.best_sample)[0], viterbi(problem)[0])
    assert hits >= 19


def test_actions_match_the_generators_truth_on_unseen_trajectories():
    """Per-step accuracy and the lane-change maneuvers' extent, against the generator."""
    trajectories = drive_many(WORLD, 40, seed=9090, steps=50)
    correct = total = 0
    for trajectory in trajectories:
        problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
        annotation = extract_actions(problem, viterbi(problem)[0])
        assert annotation.valid
        correct += int((annotation.actions == trajectory.actions).sum())
        total += len(trajectory.actions)
    assert correct / total >= 0.95


def test_a_path_across_unconnected_segments_is_invalid_and_sequences_collapse():
    lane_map = _square()
    problem = LaneAssignment(lane_map, [[5, 0], [9, 0], [15, 3.5], [19, 3.5]], gate=2.0)
    annotation = extract_actions(problem, viterbi(problem)[0])
    assert annotation.valid and ACTIONS[annotation.actions[1]] == "lane_change_left"
    jump = LaneAssignment(_square(), [[5, 0], [55, 50], [5, 0]], gate=2.0)
    assert not extract_actions(jump, viterbi(jump)[0]).valid
    assert ordered_sequence([0, 0, 3, 3, 0, 1]) == ("c", "ll", "c", "tl")
    sequences = likely_sequences(problem, 3)
    assert sequences[0][0] == annotation.ordered() and 0 < sequences[0][1] <= 1 + 1e-9
    assert sum(p for _, p in sequences) <= 1 + 1e-9


@pytest.mark.slow
def test_cli_generate_and_annotate(tmp_path):
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", "lanes", *args],  # noqa: E731
                                       capture_output=True, text=True, timeout=600)
    data = tmp_path / "city"
    done = run("generate", "--out", str(data), "--trajectories", "20", "--seed", "5")
    assert done.returncode == 0, done.stderr
    assert run("generate", "--out", str(data)).returncode == 2      # not over an existing folder
    rows = json.loads((data / "trajectories.json").read_text())["trajectories"]
    rows.append({"id": "lost", "positions": [[1000.0, 1000.0], [1001.0, 1000.0]]})
    (data / "trajectories.json").write_text(json.dumps({"trajectories": rows}))
    out = tmp_path / "annotations.json"
    done = run("annotate", str(data), "--out", str(out), "--paths", "3")
    assert done.returncode == 0, done.stderr
    accuracy = float(done.stdout.split("step accuracy ")[1].split(",")[0])
    annotations = json.loads(out.read_text())["annotations"]
    truth = [np.array([ACTIONS.index(a) for a in r["actions"]]) for r in rows[:-1]]
    mine = [np.array([ACTIONS.index(a) for a in a["actions"]]) for a in annotations[:-1]]
    assert accuracy == pytest.approx(np.mean(np.concatenate(truth) == np.concatenate(mine)), abs=1e-4)
    assert accuracy >= 0.9 and "off the map" in annotations[-1]["error"]
    assert "1 of 21 trajectories have no annotation" in done.stderr
    before = out.read_text()
    for args, words in [(["annotate", str(data), "--out", str(out)], "exists"),
                        (["annotate", str(data), "--alpha", "0"], "--alpha"),
                        (["annotate", str(tmp_path / "nowhere")], "does not exist"),
                        (["annotate", str(data), "--solver", "nope"], "nope")]:
        done = run(*args)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert words in done.stderr and len(done.stderr.strip().splitlines()) <= 2
    assert out.read_text() == before


def test_problem_files_round_trip_and_the_generic_cli_solves_them(tmp_path):
    """A problem saved as JSON loads back with the same optimum; ``qvision solve`` decodes
    it with the family's viterbi solver like any other."""
    problem = LaneAssignment.generate(seed=3, steps=12)
    path = tmp_path / "lanes.json"
    problem.to_json(path)
    again = qvision.load(path)
    assert viterbi(again)[1] == pytest.approx(viterbi(problem)[1], abs=1e-9)
    done = subprocess.run([sys.executable, "-m", "qvision.cli", "solve", str(path), "--solver", "viterbi"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{viterbi(problem)[1]:.4f}"[:6] in done.stdout


def test_annealers_end_where_the_programs_energy_resolution_is_resolved():
    """The family states the cost difference to resolve; the annealing schedule's cold end
    makes it a 1 % move (without it, the cap read off the biases ends far hotter)."""
    from qvision.plugins_api.annealing import logical_beta_range

    program = LaneAssignment.generate(seed=4, steps=20).compile()
    hot, cold = logical_beta_range(program, program.to_bqm(program.multiplier_vector(None)))
    assert cold == pytest.approx(math.log(100) / program.energy_resolution)
    program.energy_resolution = None
    assert logical_beta_range(program, program.to_bqm(program.multiplier_vector(None)))[1] < cold / 4
    with pytest.raises(ValidationError, match="energy_resolution"):
        qvision.BinaryProgram(range(2), energy_resolution=-1.0)


def test_block_sequences_follow_eq_2_5_to_2_7_against_a_loop():
    """The two-block ranking equals a plain loop over action pairs and switch steps."""
    from qvision.problems.lanes.actions import ABBREVIATIONS, block_sequences

    rng = np.random.default_rng(3)
    p = rng.dirichlet(np.ones(5), size=12)
    ranked = block_sequences(p, count=30)
    scores = {}
    for a in range(5):
        scores[(a,)] = p[:, a].min()
        for b in range(5):
            if a != b:
                scores[(a, b)] = max(p[:s + 1, a].min() * p[s + 1:, b].min() for s in range(11))
    expected = sorted(scores.items(), key=lambda item: -item[1])[:30]
    assert [seq for seq, _ in ranked] == [tuple(ABBREVIATIONS[ACTIONS[a]] for a in k) for k, _ in expected]
    np.testing.assert_allclose([s for _, s in ranked], [s for _, s in expected])
    sure = np.zeros((10, 5))
    sure[:6, 0], sure[6:, 3] = 1, 1                      # cruise, then a left lane change
    assert block_sequences(sure, 1)[0] == (("c", "ll"), 1.0)


def test_the_annotation_fast_paths_compute_what_they_replace():
    from scipy.signal import savgol_filter

    from qvision.problems.lanes import actions
    from qvision.problems.lanes.model import (
        DEFAULT_WEIGHTS,
        cached_transitions,
        transition_weights,
    )

    rng = np.random.default_rng(8)
    for n in (9, 10, 31, 200):  # the fixed Savitzky–Golay operators against scipy's per-call fit
        x = rng.normal(size=n) * 3
        np.testing.assert_allclose(actions._smoothed(x), savgol_filter(x, 9, 2), atol=1e-12)
    for _ in range(20):  # the ramp table against the cosine at every cell, bit for bit
        n = int(rng.integers(9, 90))
        lateral, shift = rng.normal(size=n), float(rng.normal() * 3)
        starts, ends = np.arange(-int(rng.integers(0, 40)), n // 2), np.arange(n // 2, n + 30)
        s0, s1 = np.repeat(starts, len(ends)), np.tile(ends, len(starts))
        keep = s1 > s0
        s0, s1 = s0[keep], s1[keep]
        u = np.clip((np.arange(n)[None] - s0[:, None] + 0.5) / (s1 - s0 + 1)[:, None], 0, 1)
        residual = lateral[None] - shift * (0.5 - 0.5 * np.cos(np.pi * u))
        residual -= residual.mean(axis=1, keepdims=True)
        sse = (residual ** 2).sum(axis=1)
        best = int(np.argmin(sse))
        assert actions._ramp_grid(lateral, starts, ends, shift) == (int(s0[best]), int(s1[best]), float(sse[best]))
    trajectory = drive(WORLD, np.random.default_rng(3), steps=60)
    problem = LaneAssignment(WORLD.lane_map, trajectory.positions)
    steps = np.arange(0, 60, 7)
    segments = np.unique(problem.segment)[:6]
    np.testing.assert_array_equal(problem.lateral_offsets(steps, segments),  # candidates or projection
                                  WORLD.lane_map.project(problem.positions[steps])[1][:, segments])
    matrix = cached_transitions(WORLD.lane_map, DEFAULT_WEIGHTS)
    u, v = rng.integers(0, WORLD.lane_map.num_segments, (2, 3000))
    u[:500], v[:500] = matrix.nonzero()[0][:500], matrix.nonzero()[1][:500]
    np.testing.assert_array_equal(transition_weights(WORLD.lane_map, DEFAULT_WEIGHTS, u, v),
                                  np.asarray(matrix[u, v]).ravel())


def test_batched_annotation_equals_one_trajectory_at_a_time(monkeypatch):
    from qvision.problems.lanes import annotate

    monkeypatch.setattr(annotate, "ANNOTATE_BATCH", 7)  # batches that cut the rows unevenly
    rng = np.random.default_rng(2)
    rows = [{"id": str(k), "positions": t.positions[:int(rng.integers(2, 80))]}
            for k, t in enumerate(drive_many(WORLD, 24, seed=9, steps=80))]
    rows.insert(5, {"id": "lost", "positions": [[1e4, 1e4], [1e4 + 1, 1e4]]})
    batched = annotate.annotate_all(WORLD.lane_map, rows, paths=2, progress=False)
    single = [annotate.annotate_one(WORLD.lane_map, row, paths=2) for row in rows]
    assert [a.to_dict() for a in batched] == [a.to_dict() for a in single]
    assert "off the map" in batched[5].error and sum(a.error is None for a in batched) == 24
