"""The exclusion encoding of frame assignment against the thesis encoding: the same
labellings with the same objectives (brute force over every state), per-exclusion
multipliers that keep the optimum the ground state, and samplers on window parts."""

import itertools
import subprocess
import sys

import numpy as np
import pytest

import qvision
from qvision.errors import UnsupportedProblemError, ValidationError
from qvision.problems.mot import (
    ExclusionFrameAssignmentMOT,
    FrameAssignmentMOT,
    synthetic_scenario,
)
from qvision.program.spaces import PartialInjections


def random_problem(counts, tracks, gap, seed):
    rng = np.random.default_rng(seed)
    n = sum(counts)
    frame_of = np.repeat(np.arange(len(counts)), counts)
    a, b = np.triu_indices(n, 1)
    keep = frame_of[a] != frame_of[b]
    sim = np.column_stack([a[keep], b[keep], rng.uniform(-1, 1, keep.sum())])
    return dict(detections_per_frame=counts, similarity=sim, num_tracks=tracks, max_gap=gap,
                beta=float(rng.uniform(-0.5, 0.2)))


CASES = [((2, 2), 2, 1, 0), ((1, 2, 1), 2, 2, 1), ((2, 1, 2), 1, 2, 2), ((2, 2, 2), 2, 2, 3),
         ((3, 1, 2), 3, 1, 4)]


@pytest.mark.parametrize("counts, tracks, gap, seed", CASES)
def test_every_state_is_a_labelling_of_the_thesis_problem_with_its_objective(counts, tracks, gap, seed):
    data = random_problem(counts, tracks, gap, seed)
    thesis, exclusion = FrameAssignmentMOT(**data), ExclusionFrameAssignmentMOT(**data)
    program = exclusion.compile()
    states = np.array(list(itertools.product([0, 1], repeat=program.num_variables)), dtype=np.uint8)
    feasible = states[program.is_feasible(states)]
    assert len(feasible) == PartialInjections.count_for(thesis.counts, tracks)
    on = feasible.reshape(len(feasible), -1, tracks)
    labels = np.where(on.any(axis=2), on.argmax(axis=2), -1)  # track slots, not renumbered
    # Each state is the encoding of its labelling, and scores what the thesis program does.
    assert np.array_equal(exclusion.encode(labels), feasible)
    assert np.allclose(program.objective(feasible), thesis.compile().objective(thesis.encode(labels)))
    assert np.allclose(program.objective(feasible),
                       [thesis.objective_of(exclusion.decode(z)) for z in feasible])


@pytest.mark.parametrize("counts, tracks, gap, seed", CASES)
def test_exclusion_multipliers_make_the_feasible_optimum_the_ground_state(counts, tracks, gap, seed):
    data = random_problem(counts, tracks, gap, seed)
    exclusion = ExclusionFrameAssignmentMOT(**data)
    program = exclusion.compile()
    lam = exclusion.exclusion_multipliers()
    assert lam.shape == (len(program.penalty_rows),)
    assert lam.max() <= program.default_multiplier() * (1 + 1e-9)  # never above the one bound
    assert np.array_equal(program.multiplier_vector(None), lam)  # what "provable" means here
    exact = qvision.solve(FrameAssignmentMOT(**data), solver="exhaustive").objective
    ground = qvision.solve(program, solver="exhaustive", use_structure=False, multipliers=lam,
                           num_samples=1)
    assert ground.result.feasible[0]
    assert ground.result.energies[0] == pytest.approx(exact)


def test_multipliers_below_the_proof_let_an_infeasible_state_win():
    # Two detections of one frame that both attract the next frame's detection: without a
    # penalty both join its track, which no labelling can do.
    sim = np.array([[0, 2, 0.9], [1, 2, 0.9]])
    exclusion = ExclusionFrameAssignmentMOT([2, 1], sim, 1, max_gap=1)
    program = exclusion.compile()
    lam = exclusion.exclusion_multipliers()
    for scale, feasible in [(1.0, True), (0.5, False)]:
        ground = qvision.solve(program, solver="exhaustive", use_structure=False,
                               multipliers=lam * scale, num_samples=1)
        assert bool(ground.result.feasible[0]) is feasible


def test_encode_and_decode_round_trip_and_refuse_a_track_twice_in_a_frame(rng):
    problem = ExclusionFrameAssignmentMOT.generate(frames=4, detections=3, tracks=4, seed=2)
    for _ in range(20):
        labels = np.concatenate([rng.permutation(np.r_[np.arange(4), -1, -1, -1])[:3] for _ in range(4)])
        assert np.array_equal(problem.decode(problem.encode(labels)).labels,
                              problem.tracking_from_labels(labels).labels)
    with pytest.raises(ValidationError, match="two detections in a frame"):
        problem.encode(np.array([0, 0, 1] + [-1] * 9))
    with pytest.raises(ValidationError, match="labels"):
        problem.encode(np.full(12, 7))
    # An infeasible sample still decodes to a labelling: the first track, the first detection.
    z = np.zeros(problem.num_variables, dtype=np.uint8)
    z[problem.variable(np.array([0, 0, 0]), np.array([0, 0, 1]), np.array([1, 2, 1]))] = 1
    assert problem.decode(z).labels[:3].tolist() == [0, -1, -1]


def test_size_estimate_counts_the_compiled_variables_and_exclusions():
    problem = ExclusionFrameAssignmentMOT.generate(frames=5, detections=3, tracks=4, seed=0)
    program, size = problem.compile(), problem.size_estimate()
    assert size.variables == program.num_variables == problem.num_detections * 4
    assert size.couplings >= len(program.exclusions)
    assert len(program.exclusions) == 15 * 6 + 5 * 3 * 4


def test_json_round_trip_keeps_the_encoding(tmp_path):
    problem = ExclusionFrameAssignmentMOT.generate(frames=3, detections=2, seed=1)
    path = tmp_path / "p.json"
    problem.to_json(path)
    loaded = qvision.load(path)
    assert type(loaded) is ExclusionFrameAssignmentMOT
    assert qvision.solve(loaded, solver="exhaustive").objective == pytest.approx(
        qvision.solve(problem, solver="exhaustive").objective)


@pytest.mark.needs("pyscipopt")
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_neal_on_the_exclusion_encoding_finds_the_exact_optimum(seed):
    scenario = synthetic_scenario(5, 3, sigma=0.3, max_gap=3, num_tracks=4, seed=seed)
    exclusion = ExclusionFrameAssignmentMOT.from_dict(scenario.problem.to_dict())
    exact = qvision.solve(scenario.problem, solver="scip").objective
    sampled = qvision.solve(exclusion, solver="neal", seed=seed, num_reads=20)
    assert sampled.objective == pytest.approx(exact)
    # At the default ("auto") the encoding's own proof is used at once, in one round.
    assert [h["source"] for h in sampled.info["multiplier_history"]] == ["row proof"]
    lam = sampled.program.multiplier_vector(None)
    assert np.allclose(lam, exclusion.exclusion_multipliers())
    assert sampled.info["multipliers"] == pytest.approx(lam.tolist())


def test_feasible_anneal_refuses_the_exclusion_encoding_before_any_window():
    from qvision.problems.mot.window_solve import track

    problem = ExclusionFrameAssignmentMOT.generate(frames=3, detections=2, seed=1)
    with pytest.raises(qvision.QvisionError, match="feasible"):
        qvision.solve(problem, solver="feasible-anneal")
    # Refused by the solver itself, not by a window that failed in a worker.
    with pytest.raises(UnsupportedProblemError, match="feasible move set") as refused:
        track(np.arange(4), np.array([[0, 1, 0.5]]), solver="feasible-anneal",
              encoding="exclusion", progress=False)
    assert "window" not in str(refused.value)


def test_track_picks_the_encoding_by_solver_and_refuses_an_unknown_one():
    from qvision.problems.mot.window_solve import encoding_for, track

    assert encoding_for("neal") == "exclusion" and encoding_for("scip") == "thesis"
    assert encoding_for("neal", "thesis") == "thesis"
    with pytest.raises(ValidationError, match="encoding"):
        encoding_for("scip", "exclusions")
    with pytest.raises(ValidationError, match="encoding"):
        track(np.zeros(2, dtype=int), np.zeros((0, 3)), encoding=["thesis"])


@pytest.mark.needs("pyscipopt")
def test_track_solves_parts_in_either_encoding_to_the_same_optimum():
    from qvision.problems.mot.window_solve import track

    scenario = synthetic_scenario(12, 3, sigma=0.2, max_gap=2, num_tracks=4, seed=5)
    problem = scenario.problem
    sim = np.column_stack([problem.pair_a, problem.pair_b, problem.pair_score])
    runs = {encoding: track(problem.frame_of, sim, solver="scip", window=6, max_gap=2,
                            progress=False, workers=0, encoding=encoding)
            for encoding in ("thesis", "exclusion")}
    assert {w.encoding for r in runs.values() for w in r.windows} == {"thesis", "exclusion"}
    objectives = {e: [w.objective for w in r.windows] for e, r in runs.items()}
    assert np.allclose(objectives["thesis"], objectives["exclusion"])
    neal = track(problem.frame_of, sim, solver="neal", window=6, max_gap=2, progress=False,
                 workers=0, seed=0)
    assert np.allclose([w.objective for w in neal.windows], objectives["thesis"])
    assert {w.encoding for w in neal.windows} == {"exclusion"}
    # Ties are cut the same way whichever solver found the optimum.
    assert all(np.array_equal(neal.labels, r.labels) for r in runs.values())


@pytest.mark.slow
def test_cli_names_a_bad_encoding_or_one_the_solver_cannot_take_in_one_line(tmp_path):
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", *args],  # noqa: E731
                                       capture_output=True, text=True)
    assert run("sample", "TUD-Campus", "--out", str(tmp_path / "seq")).returncode == 0
    for args, message in [(["--encoding", "onehot"], "'onehot' is not one of 'auto', 'thesis', 'exclusion'"),
                          (["--solver", "feasible-anneal", "--encoding", "exclusion"], "feasible move set")]:
        proc = run("track", str(tmp_path / "seq"), *args)
        assert proc.returncode == 2, proc.stderr
        assert message in proc.stderr and "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 or "usage:" in proc.stderr


@pytest.mark.parametrize("cls", [FrameAssignmentMOT, ExclusionFrameAssignmentMOT])
@pytest.mark.parametrize("solver", ["exhaustive", "scip", "neal", "tabu"])
def test_frames_without_detections_have_one_answer_in_either_encoding(cls, solver):
    if solver == "scip":
        pytest.importorskip("pyscipopt")
    sol = qvision.solve(cls([0, 0], np.zeros((0, 3)), 2), solver=solver)
    assert sol.objective == 0.0 and sol.best.tracks == [] and sol.feasible


@pytest.mark.parametrize("cls", [FrameAssignmentMOT, ExclusionFrameAssignmentMOT])
def test_both_encodings_refuse_a_track_twice_in_a_frame_row_by_row(cls):
    problem = cls.generate(frames=3, detections=2, seed=1)
    # Two labellings may each use track 0 in frame 0; one may not use it twice there.
    assert problem.encode(np.array([[0, 1, 1, 0, -1, -1], [1, 0, 0, 1, 0, 1]])).shape[0] == 2
    with pytest.raises(ValidationError, match="two detections in a frame"):
        problem.encode(np.array([[0, 1, 1, 0, -1, -1], [1, 1, 0, 1, 0, 1]]))
