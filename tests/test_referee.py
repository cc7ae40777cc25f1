"""The referee family: generator rules checked by direct formulas, folders that refuse bad
input and lose nothing, and the fusion chain's QUBO against Viterbi, enumeration and
forward-backward."""

import itertools
import json

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.problems.referee.body import (
    JOINTS,
    MIRRORED_JOINTS,
    Performer,
    arm_angles,
    skeleton,
)
from qvision.problems.referee.folders import load_samples, load_stream, save_samples
from qvision.problems.referee.fusion import (
    FusionSettings,
    RefereeFusion,
    Reliability,
    signal_accuracy,
    voted_accuracy,
)
from qvision.problems.referee.generator import generate_domain
from qvision.problems.referee.signals import NUM_CLASSES, SIGNALS, mirror_class
from qvision.problems.referee.views import (
    IMAGE,
    REFEREE,
    Camera,
    DetectorSettings,
    detect,
    project,
    random_camera,
)

# -- signals and bodies ----------------------------------------------------------------------

def test_every_signal_but_full_time_has_its_mirror_and_joints_mirror_back():
    mirrored = mirror_class(np.arange(NUM_CLASSES))
    assert (mirror_class(mirrored) == np.arange(NUM_CLASSES)).all()
    alone = [s.id for s in SIGNALS if mirrored[s.id] == s.id]
    assert alone == [0, 11]
    assert (MIRRORED_JOINTS[MIRRORED_JOINTS] == np.arange(17)).all()
    assert JOINTS[MIRRORED_JOINTS[JOINTS.index("left_wrist")]] == "right_wrist"


def test_a_mirrored_signal_is_the_body_reflected_through_its_own_centre_plane():
    """With no asymmetry or tremor, kick-in right is kick-in left reflected in x (the
    referee faces +y): the same keyframes on the other arm."""
    person = Performer(tremor=0.0, sway=0.0, asymmetry=0.0)
    left = skeleton(arm_angles(1, person, 30, np.random.default_rng(0), start=0.2), person)
    right = skeleton(arm_angles(2, person, 30, np.random.default_rng(0), start=0.2), person)
    reflected = left[:, MIRRORED_JOINTS] * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(reflected, right, atol=1e-9)
    wrist = JOINTS.index("left_wrist")
    shoulder = JOINTS.index("left_shoulder")
    assert left[-1, wrist, 2] == pytest.approx(left[-1, shoulder, 2], abs=0.01)  # arm horizontal
    assert left[-1, wrist, 0] < left[-1, shoulder, 0] - 0.4                      # out to the left (-x)


def test_projection_centres_the_optical_axis_and_loses_what_is_behind():
    camera = Camera(0.0, 0.0, 0.5, 90.0, 0.0)  # looks along +y
    pixels, inside = project(np.array([[0.0, 3.0, 0.5], [0.0, -3.0, 0.5], [10.0, 1.0, 0.5]]), camera)
    np.testing.assert_allclose(pixels[0], [IMAGE[0] / 2, IMAGE[1] / 2])
    assert inside.tolist() == [True, False, False]


def test_hard_views_follow_the_thesis_rule_computed_directly():
    rng = np.random.default_rng(3)
    for _ in range(200):
        c = random_camera(rng)
        near_sideline = (c.y - REFEREE[1]) < 1.5
        oblique = np.degrees(np.arctan2(abs(c.x - REFEREE[0]), c.y - REFEREE[1])) > 45
        assert c.hard == (near_sideline or oblique)


def test_the_detector_loses_joints_outside_the_image_and_keeps_coordinates_finite():
    person = Performer()
    joints = skeleton(arm_angles(11, person, 20, np.random.default_rng(1)), person, position=REFEREE)
    close = Camera(0.0, REFEREE[1] + 0.9, 0.5, 90.0, 0.0)  # hands over the head leave the top
    seen = detect(joints, close, DetectorSettings(drop=0.0, miss=0.0, miss_growth=0.0), np.random.default_rng(2))
    _, inside = project(joints, close)
    assert np.all(np.isfinite(seen))
    assert ((seen[..., 2] > 0) == inside).all()  # no misses asked for: lost exactly what is outside
    assert not inside[:, JOINTS.index("left_wrist")].any()


def test_domains_are_seeded_and_follow_their_rules():
    a, b = generate_domain("studio", seed=4, repeats=1), generate_domain("studio", seed=4, repeats=1)
    np.testing.assert_array_equal(a.keypoints, b.keypoints)
    assert 12 not in a.label and set(range(NUM_CLASSES)) - {12} == set(a.label.tolist())
    assert not a.hard.any()  # one robot right in front
    real, game = generate_domain("real", seed=4, repeats=1), generate_domain("game", seed=4, repeats=1)
    assert set(real.performer.tolist()).isdisjoint(game.performer.tolist())
    assert (real.keypoints[..., 2] == 0).mean() > (game.keypoints[..., 2] == 0).mean()  # harsher detector


# -- folders and the command line --------------------------------------------------------------

def test_a_dataset_folder_round_trips_and_bad_folders_are_one_line(tmp_path):
    samples = generate_domain("studio", seed=1, repeats=1, performers=2)
    save_samples(samples, tmp_path / "d")
    back = load_samples(tmp_path / "d")
    np.testing.assert_array_equal(back.keypoints, samples.keypoints)
    assert back.domain.tolist() == samples.domain.tolist()
    assert json.loads((tmp_path / "d" / "meta.json").read_text())["format"] == "qvision-referee-samples"
    with pytest.raises(qvision.ValidationError, match="not a folder"):
        load_samples(tmp_path / "missing")
    with pytest.raises(qvision.ValidationError, match="has no stream.npz"):
        load_stream(tmp_path / "d")
    bad = tmp_path / "nan"
    save_samples(samples, bad)
    with np.load(bad / "samples.npz") as data:
        arrays = dict(data)
    arrays["keypoints"][0, 0, 0, 0] = np.nan
    np.savez(bad / "samples.npz", **arrays)
    with pytest.raises(qvision.ValidationError, match="NaN"):
        load_samples(bad)


def test_generate_refuses_an_existing_folder_and_fuse_refuses_one_robot(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["referee", "generate", "--domain", "studio", "--repeats", "1", "--out", str(out)]) == 0
    before = (out / "samples.npz").read_bytes()
    assert main(["referee", "generate", "--domain", "game", "--repeats", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--force" in err
    assert (out / "samples.npz").read_bytes() == before
    one = tmp_path / "one"
    assert main(["referee", "generate", "--stream", "--robots", "1", "--seconds", "4", "--out", str(one)]) == 0
    capsys.readouterr()
    assert main(["referee", "fuse", str(one)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "at least 2 robots" in err


# -- fusion --------------------------------------------------------------------------------------

def _evidence(rng, robots, steps, concentration=0.4):
    return rng.dirichlet(np.full(NUM_CLASSES, concentration), size=(robots, steps))


SHORT = FusionSettings(min_duration=1, push_duration=1, start=0.3, end=0.3)


@pytest.mark.parametrize("seed", range(60))
def test_the_qubo_optimum_is_the_viterbi_path_by_enumeration(seed):
    rng = np.random.default_rng(seed)
    problem = RefereeFusion(_evidence(rng, 3, 3), rng.uniform(0.3, 1.0, size=3), SHORT)
    exact = qvision.solve(problem, solver="exhaustive")
    fast = qvision.solve(problem, solver="viterbi")
    assert exact.objective == pytest.approx(fast.objective, abs=1e-9)
    assert exact.objective == pytest.approx(problem.chain().viterbi()[1], abs=1e-9)


@pytest.mark.slow
@pytest.mark.needs("pyscipopt")
@pytest.mark.parametrize("seed", range(40))
def test_the_qubo_optimum_is_the_viterbi_path_by_scip_on_longer_streams(seed):
    rng = np.random.default_rng(100 + seed)
    settings = FusionSettings(min_duration=3, push_duration=2, start=0.15, end=0.12)
    problem = RefereeFusion(_evidence(rng, 4, 24, 0.2), rng.uniform(0.3, 1.0, size=4), settings)
    miqp = qvision.solve(problem, solver="scip")
    assert miqp.feasible and miqp.result.info["status"] == "optimal"
    assert miqp.objective == pytest.approx(problem.chain().viterbi()[1], abs=1e-6)


def _known_case():
    """Two robots, three steps, the shortest durations: the optimum by enumerating every
    label path with the grammar and costs written out here, not by the problem."""
    import itertools

    from qvision.problems.referee.signals import DYNAMIC_CLASSES

    rng = np.random.default_rng(5)
    p = rng.dirichlet(np.full(NUM_CLASSES, 0.3), size=(2, 3))
    lam = np.array([0.9, 0.6])
    s = FusionSettings(min_duration=1, push_duration=1, start=0.3, end=0.4, dynamic_share=0.2)
    problem = RefereeFusion(p, lam, s)

    def evidence(t, classes):
        return -sum(np.log(lam[r] * p[r, t, list(classes)].sum() + (1 - lam[r]) * len(classes) / NUM_CLASSES)
                    for r in range(2))

    states = [("idle", 0)] + [("hold", c) for c in range(1, NUM_CLASSES)] + [("push", c) for c in DYNAMIC_CLASSES]

    def step(a, b):
        (ka, ca), (kb, cb) = a, b
        static = (1 - s.dynamic_share) / 11
        if ka == "idle":
            return {("idle", 0): -np.log(1 - s.start)}.get(b, -np.log(s.start * static) if kb == "hold"
                                                        and cb not in DYNAMIC_CLASSES else
                                                        -np.log(s.start * s.dynamic_share / 2) if kb == "push"
                                                        else np.inf)
        if ka == "push":
            return -np.log(1 - s.end) if b == a else -np.log(s.end) if b == ("hold", ca) else np.inf
        return -np.log(1 - s.end) if b == a else -np.log(s.end) if b == ("idle", 0) else np.inf

    best = np.inf
    for path in itertools.product(states, repeat=3):
        cost = sum(evidence(t, DYNAMIC_CLASSES if k == "push" else (c,)) for t, (k, c) in enumerate(path))
        cost += sum(step(a, b) for a, b in zip(path, path[1:]))
        best = min(best, cost)
    return problem, float(best)


@pytest.mark.parametrize("solver, params", [("exhaustive", {}), ("viterbi", {}), ("neal", {"seed": 1}),
                                            ("tabu", {"seed": 1}),
                                            pytest.param("scip", {}, marks=pytest.mark.needs("pyscipopt"))])
def test_solvers_find_the_optimum_worked_out_by_enumerating_label_paths(solver, params):
    problem, best = _known_case()
    assert qvision.solve(problem, solver=solver, **params).objective == pytest.approx(best, abs=1e-9)


def _stream_evidence(seeds, seconds):
    """The shipped recogniser's evidence on generated streams (5 robots), with the shipped
    fusion model: what ``qvision referee fuse`` decodes."""
    from qvision.problems.referee.fusion import shipped_fusion
    from qvision.problems.referee.recogniser import shipped_recogniser
    from qvision.problems.referee.streams import generate_stream, observe

    recogniser = shipped_recogniser()
    reliability, settings, _ = shipped_fusion()
    for seed in seeds:
        evidence = observe(generate_stream(seed, robots=5, seconds=seconds), recogniser)
        yield RefereeFusion(evidence.probabilities, reliability.weights(evidence.viewpoints), settings)


@pytest.mark.needs("torch")
def test_the_qubo_optimum_is_the_viterbi_path_on_generated_streams_by_enumeration():
    """60 generated streams, 3 steps each from a random place: every allowed path enumerated."""
    rng = np.random.default_rng(0)
    for whole in _stream_evidence(range(700, 760), seconds=6):
        t = int(rng.integers(0, whole.num_steps - 3))
        problem = RefereeFusion(whole.probabilities[:, t:t + 3], whole.weights, whole.settings)
        exact = qvision.solve(problem, solver="exhaustive")
        assert exact.objective == pytest.approx(problem.chain().viterbi()[1], abs=1e-9)
        assert exact.result.info["num_feasible"] == problem.compile().feasible_space.count()


@pytest.mark.slow
@pytest.mark.needs("torch", "pyscipopt")
def test_the_qubo_optimum_is_the_viterbi_path_on_generated_streams_by_scip():
    """16 more generated streams of 8.5 s (23 steps of 61 states), solved by SCIP."""
    for problem in _stream_evidence(range(760, 776), seconds=8.5):
        miqp = qvision.solve(problem, solver="scip")
        assert miqp.result.info["status"] == "optimal"
        assert miqp.objective == pytest.approx(problem.chain().viterbi()[1], abs=1e-6)


def test_boltzmann_after_exhaustive_reproduces_forward_backward():
    rng = np.random.default_rng(7)
    problem = RefereeFusion(_evidence(rng, 2, 3), np.array([0.9, 0.7]), SHORT)
    paths = problem.compile().feasible_space.count()
    solution = qvision.solve(problem, solver="exhaustive", num_samples=paths, post="boltzmann")
    posterior = solution.posterior
    assert posterior.exact and posterior.log_partition == pytest.approx(problem.chain().log_partition(), abs=1e-6)
    labels = np.stack([problem.decode(z).labels for z in posterior.samples])
    by_enumeration = np.zeros((problem.num_steps, NUM_CLASSES))
    for t in range(problem.num_steps):
        np.add.at(by_enumeration[t], labels[:, t], posterior.probabilities)
    np.testing.assert_allclose(by_enumeration, problem.class_marginals(), atol=1e-6)


def test_the_conditional_likelihood_is_the_share_of_paths_with_those_labels():
    rng = np.random.default_rng(9)
    problem = RefereeFusion(_evidence(rng, 2, 3), np.array([0.8, 0.5]), SHORT)
    chain = problem.chain()
    paths = np.array(list(itertools.product(*[range(k) for k in chain.counts])))
    costs = chain.cost(paths)
    weights = np.exp(-costs[np.isfinite(costs)])
    labels = np.array([problem.labels_of_states(p) for p in paths[np.isfinite(costs)]])
    target = labels[np.argmax(weights)]
    share = weights[(labels == target).all(axis=1)].sum() / weights.sum()
    assert problem.log_likelihood(target) == pytest.approx(np.log(share))


def test_a_signal_is_right_when_its_steps_say_it_and_the_vote_counts_robots():
    truth = np.array([0, 0, 3, 3, 3, 0, 0, 12, 12, 12, 0])
    said = np.array([0, 0, 0, 3, 3, 3, 0, 1, 12, 12, 12])
    assert signal_accuracy(said, truth) == 1.0
    assert signal_accuracy(np.zeros_like(truth), truth) == 0.0
    robots = np.zeros((3, len(truth), NUM_CLASSES))
    robots[:, :, 0] = 1.0
    robots[:2, 2:5, 0], robots[:2, 2:5, 3] = 0.0, 1.0  # two of three see the 3
    assert voted_accuracy(robots, truth) == 0.5


@pytest.mark.parametrize("kwargs, field", [
    ({"probabilities": np.ones((2, 3, 5))}, "probabilities"),
    ({"probabilities": np.full((2, 3, NUM_CLASSES), np.nan)}, "probabilities"),
    ({"probabilities": np.full((2, 3, NUM_CLASSES), 0.5)}, "probabilities"),
    ({"weights": [0.5, 1.5]}, "weights"),
    ({"weights": [0.5]}, "weights"),
    ({"settings": FusionSettings(min_duration=0)}, "min_duration"),
    ({"settings": FusionSettings(start=1.0)}, "start"),
])
def test_bad_fusion_inputs_name_their_field(kwargs, field):
    arguments = {"probabilities": np.full((2, 3, NUM_CLASSES), 1 / NUM_CLASSES), **kwargs}
    with pytest.raises(qvision.ValidationError, match=field):
        RefereeFusion(**arguments)


def test_reliability_is_a_probability_falling_with_what_the_fit_says():
    model = Reliability((2.0, -0.5, 0.0, -3.0))
    w = model.weights(np.array([[1.0, 0.1, 0.0], [6.0, 0.1, 0.0], [1.0, 0.1, 0.5]]))
    assert np.all((w > 0) & (w < 1)) and w[0] > w[1] and w[0] > w[2]


def _spoil(folder, how):
    if how == "short joints":
        with np.load(folder / "stream.npz") as data:
            arrays = dict(data)
        arrays["keypoints"] = arrays["keypoints"][:, :, :5]
        np.savez(folder / "stream.npz", **arrays)
    elif how == "not npz":
        (folder / "stream.npz").write_text("garbage")
    elif how == "bad meta":
        (folder / "meta.json").write_text("{")
    elif how == "no meta":
        (folder / "meta.json").unlink()


@pytest.mark.parametrize("how, extra, message", [
    ("short joints", [], "(robots, frames, 17, 3)"),
    ("not npz", [], "cannot be read"),
    ("bad meta", [], "is not JSON"),
    ("no meta", [], "has no meta.json"),
    (None, ["--model", "missing.npz"], "does not exist"),
    (None, ["--solver", "nael"], "did you mean 'neal'"),
    (None, ["--solver", "neal", "--param", "num_reads=0"], "num_reads"),
])
def test_a_bad_stream_or_option_for_fuse_is_one_line(how, extra, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["referee", "generate", "--stream", "--robots", "2", "--seconds", "4", "--out", "s"]) == 0
    if how:
        _spoil(tmp_path / "s", how)
    capsys.readouterr()
    assert main(["referee", "fuse", "s", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err and "Traceback" not in err


# -- interrupted generation --------------------------------------------------------------------

def _start_generate(out, cwd, *extra):
    import subprocess
    import sys

    from tests.test_hostile import answer_ctrl_c
    return subprocess.Popen([sys.executable, "-m", "qvision.cli", "referee", "generate", "--domain", "game",
                             "--repeats", "400", "--out", str(out), *extra], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=answer_ctrl_c)


@pytest.mark.slow
def test_ctrl_c_during_generate_is_one_line_and_leaves_no_folder(tmp_path):
    import signal
    import time

    process = _start_generate(tmp_path / "big", tmp_path)
    time.sleep(4.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert err.strip().splitlines()[-1] == "qvision: interrupted" and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no folder, no half-written stage


@pytest.mark.slow
def test_kill_9_during_generate_force_keeps_the_old_folder_and_a_rerun_works(tmp_path):
    import signal
    import time

    out = tmp_path / "s"
    assert main(["referee", "generate", "--domain", "studio", "--repeats", "1", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    process = _start_generate(out, tmp_path, "--force")
    time.sleep(4.0)
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=60)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert load_samples(out).domain[0] == "studio"
    # the killed run's leftovers neither block nor confuse the next one
    assert main(["referee", "generate", "--domain", "game", "--repeats", "1", "--out", str(out), "--force"]) == 0
    assert load_samples(out).domain[0] == "game"


def test_a_robot_alone_is_its_own_slice_of_the_stream():
    rng = np.random.default_rng(3)
    problem = RefereeFusion(_evidence(rng, 3, 6), np.array([0.9, 0.5, 0.7]), SHORT)
    one = problem.alone(1)
    direct = RefereeFusion(problem.probabilities[1:2], [0.5], SHORT)
    assert np.array_equal(one.chain().viterbi()[0], direct.chain().viterbi()[0])
    assert one.chain().viterbi()[1] == pytest.approx(direct.chain().viterbi()[1], abs=1e-12)
    with pytest.raises(qvision.ValidationError, match="robot"):
        problem.alone(3)
