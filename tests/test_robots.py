"""Tracklet-to-robot assignment (thesis ch. 5): model, front end, metric, baseline, tuning, CLI."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.errors import MissingDependencyError, ValidationError
from qvision.problems.robots import (
    Camera,
    GameLog,
    GameSettings,
    MPIRScorer,
    TrackletAssignment,
    Tracklets,
    build_costs,
    generate_game,
    greedy_oracle,
    identify,
    load_game,
    save_game,
    solve_windowed,
    tracklet_truth,
)
from qvision.problems.robots.features import _smooth, overlapping_pairs
from qvision.problems.robots.metrics import box_iou_pairs
from qvision.problems.robots.weights import EQUAL_WEIGHTS


@pytest.fixture(scope="module")
def game():
    return generate_game(7, GameSettings(frames=450))


@pytest.fixture(scope="module")
def costs(game):
    return build_costs(game)


@pytest.fixture(scope="module")
def problem(costs):
    return TrackletAssignment.from_costs(costs, *EQUAL_WEIGHTS)


def direct_energy(problem, robot):
    """Eq. 5.1 by loops over the definition, independent of the model's vector code."""
    total = 0.0
    for j, i in enumerate(robot):
        if i >= 0:
            total += problem.offset + sum(problem.weights[n] * c[i, j] for n, c in problem.unary.items())
            if problem.fixed_cost is not None:
                total += problem.fixed_cost[i, j]
    for p, (j, k) in enumerate(zip(problem.pair_j, problem.pair_k)):
        if robot[j] >= 0 and robot[j] == robot[k]:
            total += sum(problem.weights[n] * c[p] for n, c in problem.pairwise.items())
    return total


def random_valid(problem, rng):
    robot = np.full(problem.num_tracklets, -1)
    for j in rng.permutation(problem.num_tracklets):
        i = rng.integers(-1, problem.num_robots)
        robot[j] = i
        if i >= 0 and not problem.is_valid(robot):
            robot[j] = -1
    return robot


def small(problem, tracklets, robots=None):
    sub = problem.restricted(np.arange(tracklets), np.full(problem.num_tracklets, -1))
    return sub


def test_decoded_energy_is_eq_5_1(problem):
    rng = np.random.default_rng(0)
    program = problem.compile()
    for _ in range(5):
        robot = random_valid(problem, rng)
        z = problem.encode(robot)
        assert program.is_feasible(z)[0]
        assert program.objective(z)[0] == pytest.approx(direct_energy(problem, robot), abs=1e-9)
        assert np.array_equal(problem.decode(z).robot, robot)


def test_feasibility_matches_constraints(problem):
    """The program's exclusions hold exactly when 5.2, 5.3 and the penalties do."""
    rng = np.random.default_rng(1)
    program = problem.compile()
    checked = 0
    for _ in range(200):
        robot = rng.integers(-1, problem.num_robots, problem.num_tracklets)
        robot[problem.blocked[np.maximum(robot, 0), np.arange(len(robot))] & (robot >= 0)] = -1
        z = problem.encode(robot)
        assert program.is_feasible(z)[0] == problem.is_valid(robot)
        checked += problem.is_valid(robot)
    # Two robots on one tracklet violate 5.2.
    z = np.zeros(program.num_variables)
    j = int(np.flatnonzero((~problem.blocked).sum(axis=0) >= 2)[0])
    z[problem.variable_index[:, j][problem.variable_index[:, j] >= 0][:2]] = 1
    assert not program.is_feasible(z)[0]


def test_clique_rows_are_implied(problem):
    """Every implied row holds on every feasible sample, and covers only excluded pairs."""
    program = problem.compile()
    rng = np.random.default_rng(2)
    samples = np.array([problem.encode(random_valid(problem, rng)) for _ in range(20)])
    assert np.all(samples @ program.implied_matrix.T <= program.implied_rhs + 1e-9)
    assert len(program.exclusions_outside_implied()) < len(program.exclusions) / 10


@pytest.mark.parametrize("seed", [3, 4])
def test_exhaustive_equals_scip_and_enumeration(problem, seed):
    game = generate_game(seed, GameSettings(frames=120, robots_per_team=1))
    full = TrackletAssignment.from_costs(build_costs(game), {"loc": 0.5, "team": 0.2, "duration": 0.1,
                                                              "fallen": 0.1, "cont": 0.1}, -0.4)
    sub = small(full, min(9, full.num_tracklets))
    assert sub.num_variables <= 20
    best = min(sub.energy_of(np.array(r)) for r in itertools.product(range(-1, 2), repeat=sub.num_tracklets)
               if sub.is_valid(np.array(r)))
    for solver in ("exhaustive", "scip"):
        solution = qvision.solve(sub, solver=solver)
        assert solution.feasible
        assert solution.objective == pytest.approx(best, abs=1e-7)
        assert sub.energy_of(solution.best.robot) == pytest.approx(best, abs=1e-7)


def test_restricted_energies_add_up(problem):
    rng = np.random.default_rng(5)
    robot = random_valid(problem, rng)
    keep = np.arange(problem.num_tracklets // 2, problem.num_tracklets)
    fixed = robot.copy()
    fixed[keep] = -1
    decided = problem.energy_of(fixed)
    sub = problem.restricted(keep, fixed)
    assert sub.energy_of(robot[keep]) + decided == pytest.approx(problem.energy_of(robot), abs=1e-9)
    assert direct_energy(sub, robot[keep]) == pytest.approx(sub.energy_of(robot[keep]), abs=1e-9)
    # A tracklet overlapping a decided one on robot i may not join i.
    for j, k in problem.overlaps:
        if j not in keep and k in keep and fixed[j] >= 0:
            assert sub.blocked[fixed[j], np.flatnonzero(keep == k)[0]]


def test_windowed_equals_whole_when_one_window(problem):
    whole = qvision.solve(problem, solver="scip")
    robot, records = solve_windowed(problem, "scip", window=10_000, overlap=0)
    assert len(records) == 1
    assert problem.energy_of(robot) == pytest.approx(whole.objective, abs=1e-7)
    robot, records = solve_windowed(problem, "scip", window=150, overlap=50)
    assert len(records) == 3 and problem.is_valid(robot)
    assert problem.energy_of(robot) >= whole.objective - 1e-7


def test_json_round_trip(problem, tmp_path):
    path = tmp_path / "p.json"
    problem.to_json(path)
    again = qvision.load(path)
    program, other = problem.compile(), again.compile()
    z = problem.encode(random_valid(problem, np.random.default_rng(6)))
    assert other.objective(z)[0] == pytest.approx(program.objective(z)[0])
    assert np.array_equal(again.blocked, problem.blocked)


# ---------------------------------------------------------------- front end
def test_camera_round_trip():
    camera = Camera.looking_at([0, -8, 4.5], [0, 0.3, 0])
    points = np.random.default_rng(0).uniform([-4.5, -3], [4.5, 3], (50, 2))
    pixels = camera.project(np.column_stack([points, np.zeros(50)]))
    assert np.allclose(camera.to_field(pixels), points, atol=1e-9)


def test_smoother_recovers_constant_velocity():
    rng = np.random.default_rng(0)
    times = np.arange(90) / 30.0
    truth = np.column_stack([0.3 * times - 1, -0.2 * times + 2])
    noisy = truth + rng.normal(0, 0.05, truth.shape)
    position, velocity = _smooth(times, noisy, 0.3, 0.0025)
    differences = np.diff(noisy, axis=0) * 30.0
    assert np.abs(velocity - [0.3, -0.2]).mean() < 0.1 < np.abs(differences - [0.3, -0.2]).mean()
    assert np.abs(position - truth).mean() < 0.6 * np.abs(noisy - truth).mean()


def test_cost_terms_by_their_formulas(game, costs):
    t, log = game.tracklets, game.log
    frames = t.frames_of()
    j = int(np.argmax([len(f) for f in frames]))
    rows = t.tracklet == j
    # eq. 5.5 and 5.6 directly; eq. 5.4 against a loop over the tracklet's boxes.
    assert costs.unary["team"][0, j] == pytest.approx(1 - t.team_prob[rows, log.teams[0]].mean())
    assert costs.unary["duration"][3, j] == pytest.approx(min(1.0, 60 / rows.sum()))
    from qvision.problems.robots.features import field_trajectories

    position, _ = field_trajectories(game)
    robot = 2
    stamps = game.frame_time(t.frame[rows])
    mine = log.robots == robot
    expected = np.mean([np.hypot(*(position[rows][k] - [np.interp(s, log.times[mine], log.positions[mine, 0]),
                                                          np.interp(s, log.times[mine], log.positions[mine, 1])]))
                        for k, s in enumerate(stamps)]) / 3.0
    assert costs.unary["loc"][robot, j] == pytest.approx(expected)
    # Self-localisation separates robots: the true robot is usually the cheapest.
    truth = tracklet_truth(game)
    long = [k for k in range(t.num_tracklets) if truth[k] >= 0 and len(frames[k]) >= 60]
    best = costs.unary["loc"][:, long].argmin(axis=0)
    assert np.mean(best == truth[long]) > 0.6
    # Continuity pairs start after the earlier one ends, within θ_cont.
    start = np.array([f[0] for f in frames])
    end = np.array([f[-1] for f in frames])
    gap = start[costs.pair_k] - end[costs.pair_j]
    assert np.all((gap > 0) & (gap < 90))


def test_capped_loc_against_the_thesis_form(game, costs):
    """``loc_cap`` clips each frame's distance before the mean of eq. 5.4: it only lowers
    costs, bounds them by ``loc_cap / loc_scale``, and equals the clipped mean by hand."""
    from qvision.problems.robots.features import CostSettings, field_trajectories

    plain = build_costs(game, CostSettings(loc_cap=None))
    capped = build_costs(game, CostSettings(loc_cap=0.5))
    assert np.all(capped.unary["loc"] <= plain.unary["loc"] + 1e-12)
    assert np.all(capped.unary["loc"] <= 0.5 / 3.0 + 1e-12)
    assert np.any(capped.unary["loc"] < plain.unary["loc"] - 1e-3)
    position, _ = field_trajectories(game)
    t, log = game.tracklets, game.log
    j = int(np.argmax(np.diff(t.bounds())))
    rows = t.tracklet == j
    distance = np.hypot(*(position[rows] - log.interpolate(0, game.frame_time(t.frame[rows]))).T)
    assert capped.unary["loc"][0, j] == pytest.approx(np.minimum(distance, 0.5).mean() / 3.0)
    assert plain.unary["loc"][0, j] == pytest.approx(distance.mean() / 3.0)
    with pytest.raises(ValidationError, match="loc_cap"):
        CostSettings(loc_cap=0)


def test_centre_spot_messages_are_read_as_none():
    """``centre_radius`` drops exactly the messages on the centre spot; the costs then
    equal those of a log with those messages removed by hand, and on a game whose team
    reports the field centre, that team's robots fit their own tracklets better."""
    import dataclasses

    from qvision.problems.robots.features import CostSettings, trusted_reports

    centre = generate_game(11, GameSettings(frames=450, centre_team=1))
    log = centre.log
    on_spot = np.hypot(*log.positions.T) <= 0.25
    assert on_spot.sum() > 20  # the generator's malfunction: most of team 1's messages
    kept = trusted_reports(log)
    assert len(kept.times) == (~on_spot).sum()
    assert np.array_equal(kept.positions, log.positions[~on_spot])
    assert trusted_reports(log, CostSettings(centre_radius=None)) is log
    by_hand = dataclasses.replace(centre, log=dataclasses.replace(
        log, times=log.times[~on_spot], robots=log.robots[~on_spot], positions=log.positions[~on_spot]))
    filtered = build_costs(centre)
    assert np.array_equal(filtered.unary["loc"], build_costs(by_hand, CostSettings(centre_radius=None)).unary["loc"])
    plain = build_costs(centre, CostSettings(centre_radius=None))
    truth = tracklet_truth(centre)
    team = np.flatnonzero(log.teams == 1)
    own = [(i, j) for j, i in enumerate(truth) if i in team]
    rows, cols = np.array(own).T
    assert filtered.unary["loc"][rows, cols].mean() < plain.unary["loc"][rows, cols].mean() - 0.05
    with pytest.raises(ValidationError, match="centre_radius"):
        CostSettings(centre_radius=-1.0)


def test_overlapping_pairs_by_sets():
    frames = [np.array([0, 1, 2]), np.array([2, 3]), np.array([4]), np.array([0, 4])]
    pairs = {tuple(p) for p in overlapping_pairs(frames, 5)}
    expected = {(a, b) for a, b in itertools.combinations(range(4), 2) if set(frames[a]) & set(frames[b])}
    assert pairs == expected


def test_penalised_robot_gets_no_tracklet(game, costs):
    for robot, t0, t1 in game.log.penalties:
        seen = np.unique(game.tracklets.tracklet[(game.frame_time(game.tracklets.frame) >= t0)
                                                 & (game.frame_time(game.tracklets.frame) < t1)])
        assert costs.blocked[int(robot), seen].all()


# ---------------------------------------------------------------- metric and baseline
def naive_mpir(game, robot):
    from scipy.optimize import linear_sum_assignment

    t, g = game.tracklets, game.truth
    label = robot[t.tracklet]
    ratios = []
    for f in np.unique(g.frame):
        gi = np.flatnonzero(g.frame == f)
        bi = np.flatnonzero((t.frame == f) & (label >= 0))
        iou = np.zeros((len(bi), len(gi)))
        for a, b in enumerate(bi):
            for c, d in enumerate(gi):
                x0, y0 = max(t.box[b, 0], g.box[d, 0]), max(t.box[b, 1], g.box[d, 1])
                x1 = min(t.box[b, 0] + t.box[b, 2], g.box[d, 0] + g.box[d, 2])
                y1 = min(t.box[b, 1] + t.box[b, 3], g.box[d, 1] + g.box[d, 3])
                inter = max(0, x1 - x0) * max(0, y1 - y0)
                iou[a, c] = inter / (t.box[b, 2] * t.box[b, 3] + g.box[d, 2] * g.box[d, 3] - inter)
        weight = np.where(iou >= 0.5, iou, 0)
        r, c = linear_sum_assignment(weight, maximize=True)
        tp = sum(1 for a, b in zip(r, c) if weight[a, b] > 0 and label[bi[a]] == g.robot[gi[b]])
        ratios.append(tp / len(gi))
    return float(np.mean(ratios))


def test_mpir_matches_naive_per_frame_loop():
    game = generate_game(8, GameSettings(frames=150))
    truth = tracklet_truth(game)
    scorer = MPIRScorer(game)
    rng = np.random.default_rng(0)
    for robot in (truth, rng.integers(-1, 10, len(truth)), np.where(rng.random(len(truth)) < 0.5, truth, -1)):
        assert scorer.score_tracklets(robot) == pytest.approx(naive_mpir(game, robot), abs=1e-12)
    assert scorer.score_tracklets(np.full(len(truth), -1)) == 0.0


def test_iou_pairs_by_hand():
    a = np.array([[0, 0, 10, 10], [100, 100, 10, 10]], float)
    b = np.array([[0, 0, 10, 12], [5, 0, 10, 10]], float)
    i, j, iou = box_iou_pairs(np.array([0, 0]), a, np.array([0, 0]), b)
    assert list(zip(i, j)) == [(0, 0)] and iou[0] == pytest.approx(100 / 120)


def test_greedy_oracle_rules(game):
    truth = tracklet_truth(game)
    robot = greedy_oracle(game, truth, 300)
    frames = game.tracklets.frames_of()
    start = np.array([f[0] for f in frames])
    for r in range(game.log.num_robots):
        mine = np.flatnonzero(truth == r)
        if len(mine):
            assert robot[mine[np.argmin(start[mine])]] == r  # the oracle start
        held = np.flatnonzero(robot == r)
        for a, b in itertools.combinations(held, 2):
            assert not set(frames[a]) & set(frames[b])


def test_optimum_is_below_the_true_labelling(game, costs, problem):
    """The solver's answer costs no more than the ground truth's labelling (made valid),
    and identifies robots far better than chance."""
    truth = tracklet_truth(game)
    valid = truth.copy()
    valid[(valid >= 0) & problem.blocked[np.maximum(valid, 0), np.arange(len(valid))]] = -1
    for j, k in problem.overlaps:  # a tracker box on two robots' tracklets: keep the longer
        if valid[j] >= 0 and valid[j] == valid[k]:
            valid[j if len(problem.frames[j]) < len(problem.frames[k]) else k] = -1
    assert problem.is_valid(valid)
    out = identify(game, weights=problem.weights, offset=problem.offset, costs=costs)
    assert out.objective <= problem.energy_of(valid) + 1e-7
    scorer = MPIRScorer(game)
    chance = scorer.score_tracklets(random_valid(problem, np.random.default_rng(0)))
    assert out.mpir > chance + 0.3


# ---------------------------------------------------------------- bad input
def test_bad_inputs_name_the_field(problem, costs):
    cases = [
        (lambda: TrackletAssignment([0, 1], [np.array([1]), np.array([], int)], {}, [], [], {},
                                    {"loc": 1.0}, -0.1), "frames"),
        (lambda: TrackletAssignment.from_costs(costs, {"loc": -0.5, "team": 1.5}, -0.1), "weights"),
        (lambda: TrackletAssignment.from_costs(costs, {"loc": 0.5, "team": 0.2}, -0.1), "weights"),
        (lambda: TrackletAssignment.from_costs(costs, *EQUAL_WEIGHTS[:1], 0.2), "offset"),
        (lambda: TrackletAssignment.from_costs(costs, {"lok": 1.0}, -0.1), "weights"),
        (lambda: GameLog(["home", "visitors"], [1, 2], [0], [0], [[0, 0]]), "team"),
        (lambda: GameLog(["home"], [1], [0], [0], [[np.nan, 0]]), "log.messages"),
        (lambda: GameLog(["home"], [1], [0], [0], [[0, 0]], penalties=[[0, 5, 2]]), "log.penalties"),
        (lambda: GameLog(["home"], [1], [0], [0], [[0, 0]], penalties=[[0, 1, 5], [0, 3, 8]]), "log.penalties"),
        (lambda: Tracklets([0], [0], [[np.nan, 0, 5, 5]], [[0.5, 0.5]]), "tracklets.box"),
        (lambda: Tracklets([0, 0], [1, 1], [[0, 0, 5, 5]] * 2, [[0.5, 0.5]] * 2), "tracklets"),
    ]
    for make, field in cases:
        with pytest.raises(ValidationError) as info:
            make()
        assert field in info.value.field


def test_log_must_cover_the_video(game):
    from dataclasses import replace

    log = game.log
    short = GameLog(log.teams, log.numbers, log.times[log.times < 5], log.robots[log.times < 5],
                    log.positions[log.times < 5])
    with pytest.raises(ValidationError, match="synchronise"):
        replace(game, log=short)


# ---------------------------------------------------------------- files and CLI
def test_game_folder_round_trip(game, tmp_path):
    save_game(game, tmp_path / "g")
    again = load_game(tmp_path / "g")
    assert np.allclose(again.tracklets.box, game.tracklets.box, atol=0.01)
    assert np.array_equal(again.truth.robot, game.truth.robot)
    assert np.array_equal(again.log.teams, game.log.teams)
    with pytest.raises(ValidationError, match="not empty"):
        save_game(game, tmp_path / "g")


def test_cli_generate_solve_baseline(tmp_path, capsys):
    folder = tmp_path / "game"
    assert main(["robots", "generate", "--out", str(folder), "--frames", "300", "--seed", "2"]) == 0
    assert main(["robots", "generate", "--out", str(folder), "--frames", "300"]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    out = tmp_path / "ids.csv"
    assert main(["robots", "solve", str(folder), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "MPIR" in printed and out.exists()
    rows = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    assert set(rows[:, 1].astype(int)) <= set(range(10))
    assert main(["robots", "solve", str(folder), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["robots", "solve", str(folder), "--solver", "sciip"]) == 2
    assert "sciip" in capsys.readouterr().err
    assert main(["robots", "solve", str(tmp_path / "nowhere")]) == 2
    assert "game.json" in capsys.readouterr().err
    (tmp_path / "w.json").write_text(json.dumps({"weights": {"loc": 2.0}, "offset": -0.1}))
    assert main(["robots", "solve", str(folder), "--weights", str(tmp_path / "w.json")]) == 2
    assert "sum to" in capsys.readouterr().err
    assert main(["robots", "baseline", str(folder), "--window", "300"]) == 0
    printed = capsys.readouterr().out
    assert "oracle greedy" in printed and "memory 30 frames" in printed
    from qvision.problems.robots import load_game
    from qvision.problems.robots.baseline import oracle_deepsort, tracker_oracle
    game = load_game(folder)
    expected = 100 * MPIRScorer(game).score(tracker_oracle(game, max_age=30))
    assert f"oracle tracker (each track on its majority robot): MPIR {expected:.2f}" in printed
    tracks, robot = oracle_deepsort(game, 300)
    assert f"matched greedily): MPIR {100 * MPIRScorer(tracks).score_tracklets(robot):.2f}" in printed
    assert main(["robots", "solve", str(folder), "--solver", "neal", "--window", "150",
                 "--param", "num_reads=20"]) == 0
    assert "MPIR" in capsys.readouterr().out


def test_cli_gurobi_licence_points_to_windows(tmp_path, capsys):
    """The PyPI licence refuses a whole game with one line that names --window; the
    windowed solve then runs under the licence and matches SCIP window for window."""
    pytest.importorskip("gurobipy")
    folder = tmp_path / "game"
    assert main(["robots", "generate", "--out", str(folder), "--frames", "300", "--seed", "2"]) == 0
    capsys.readouterr()
    whole = main(["robots", "solve", str(folder), "--solver", "gurobi"])
    if whole == 0:
        pytest.skip("a full Gurobi licence is installed")
    assert whole == 2
    err = capsys.readouterr().err
    assert "--window" in err and "200" in err and "Traceback" not in err
    objectives = {}
    for solver in ("gurobi", "scip"):
        assert main(["robots", "solve", str(folder), "--solver", solver, "--window", "60", "--overlap", "0"]) == 0
        printed = capsys.readouterr().out
        objectives[solver] = float(printed.split("objective ")[1].split(",")[0])
    assert objectives["gurobi"] == pytest.approx(objectives["scip"], abs=1e-3)


# ---------------------------------------------------------------- tuning
def test_tuning_returns_what_it_scored():
    from qvision.problems.robots.tuning import tune_weights

    games = [generate_game(s, GameSettings(frames=150, robots_per_team=2)) for s in (20, 21)]
    result = tune_weights(games, particles=4, iterations=2, workers=0, progress=False)
    assert sum(result.weights.values()) == pytest.approx(1.0) and result.offset < 0
    assert all(v >= 0 for v in result.weights.values())
    assert result.evaluations == 8 and result.history == sorted(result.history)
    again = np.mean([identify(g, weights=result.weights, offset=result.offset).mpir for g in games])
    assert again == pytest.approx(result.score, abs=1e-12)
    with pytest.raises(ValidationError, match="optimiser"):
        tune_weights(games, optimiser="pso2")


def test_tuning_without_nevergrad(monkeypatch):
    import builtins

    from qvision.problems.robots.tuning import tune_weights

    real = builtins.__import__

    def no_nevergrad(name, *args, **kwargs):
        if name == "nevergrad":
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_nevergrad)
    with pytest.raises(MissingDependencyError, match="tune"):
        tune_weights([])


# -- tracklets as a tracker makes them (issue 29) ------------------------------------------------

def _relabelled(game, tracklet):
    """The same game with new tracklet ids (one per box)."""
    from dataclasses import replace

    t = game.tracklets
    return replace(game, tracklets=Tracklets(t.frame, tracklet, t.box, t.team_prob))


def test_tracklet_quality_counts_a_planted_swap_by_hand():
    from qvision.problems.robots.metrics import (
        SWITCH_RUN,
        match_boxes,
        tracklet_quality,
    )

    game = generate_game(41, GameSettings(frames=600))
    pure = tracklet_quality(game)
    assert pure.purity > 0.99 and pure.switches_per_minute == 0.0
    # Join the longest tracklet of robot 0 to the longest of robot 1 that starts after it
    # ends: one tracklet, one switch, and the joined boxes of the minority robot impure.
    robot, t = match_boxes(game), game.tracklets
    owner = tracklet_truth(game)
    length = np.diff(t.bounds())
    frames = t.frames_of()
    first = max(np.flatnonzero(owner == 0), key=lambda j: length[j])
    later = [j for j in np.flatnonzero(owner == 1) if frames[j][0] > frames[first][-1]]
    second = max(later, key=lambda j: length[j])
    ids = t.tracklet.copy()
    ids[ids == second] = first
    joined = tracklet_quality(_relabelled(game, ids))
    on = lambda j: (t.tracklet == j) & (robot >= 0)  # noqa: E731
    a, b = on(first).sum(), on(second).sum()
    assert min(a, b) >= SWITCH_RUN
    matched = (robot >= 0).sum()
    minority = min((robot[on(first)] == 0).sum() + (robot[on(second)] == 0).sum(),
                   (robot[on(first)] == 1).sum() + (robot[on(second)] == 1).sum())
    assert joined.switches_per_minute == pytest.approx(60.0 / game.duration)
    assert joined.purity == pytest.approx(pure.purity - minority / matched, abs=2 / matched)
    assert joined.tracklets == pure.tracklets - 1


def test_a_motion_tracker_swaps_robots_the_pure_tracklets_never_do():
    from qvision.problems.robots.metrics import tracklet_quality

    pure = tracklet_quality(generate_game(42, GameSettings(frames=900)))
    motion = tracklet_quality(generate_game(42, GameSettings(frames=900, tracker="motion")))
    assert pure.switches_per_minute == 0 and pure.purity > 0.99
    assert motion.switches_per_minute > 0 and motion.purity < pure.purity
    assert motion.length[0] > pure.length[0]  # it follows robots through the occlusions that break pure ones


def test_the_motion_tracklets_are_the_box_tracker_on_the_frame_boxes():
    from qvision.boxes import track_boxes

    game = generate_game(5, GameSettings(frames=200, tracker="motion"))
    t = game.tracklets
    order = np.lexsort((np.arange(len(t.frame)), t.frame))  # frame order, as the tracker saw them
    again = track_boxes(t.frame[order], t.box[order])
    # the same partition of boxes into tracklets (ids may be numbered differently)
    pairs = set(zip(t.tracklet[order].tolist(), again.tolist()))
    assert len(pairs) == t.num_tracklets == len(set(again.tolist()))


def test_an_unknown_tracker_is_one_line(tmp_path, capsys):
    with pytest.raises(ValidationError, match="tracker"):
        generate_game(0, GameSettings(frames=60, tracker="sort"))
    with pytest.raises(SystemExit) as stop:
        main(["robots", "generate", "--out", str(tmp_path / "g"), "--frames", "60", "--tracker", "sort"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'pure', 'motion'" in err and not (tmp_path / "g").exists()
    assert main(["robots", "generate", "--out", str(tmp_path / "g"), "--frames", "90", "--tracker", "motion"]) == 0


def test_candidate_cuts_follow_each_overlap_stretch_by_a_direct_loop():
    from qvision.boxes import box_iou
    from qvision.problems.robots.splitting import (
        CUT_IOU,
        MIN_PIECE,
        candidate_cuts,
        split_game,
    )

    game = generate_game(44, GameSettings(frames=300, tracker="motion"))
    t = game.tracklets
    close = np.zeros(len(t.frame), dtype=bool)
    for row in range(len(t.frame)):
        others = np.flatnonzero((t.frame == t.frame[row]) & (t.tracklet != t.tracklet[row]))
        close[row] = any(box_iou(t.box[row], t.box[o]) >= CUT_IOU for o in others)
    expected = [row for row in range(1, len(t.frame))
                if t.tracklet[row] == t.tracklet[row - 1] and close[row - 1] and not close[row]]
    assert candidate_cuts(game, min_piece=1).tolist() == expected and len(expected) > 0
    # every piece keeps at least MIN_PIECE boxes: walk each tracklet's points in order
    kept = []
    for row in expected:
        rows = np.flatnonzero(t.tracklet == t.tracklet[row])
        begin = kept[-1] if kept and t.tracklet[kept[-1]] == t.tracklet[row] else rows[0]
        if row - begin >= MIN_PIECE and rows[-1] + 1 - row >= MIN_PIECE:
            kept.append(row)
    cuts = candidate_cuts(game)
    assert cuts.tolist() == kept and 0 < len(kept) < len(expected)
    pieces = split_game(game, cuts)
    cut_tracklets = np.flatnonzero(np.bincount(pieces.parent) > 1)
    lengths = np.diff(pieces.game.tracklets.bounds())
    assert lengths[np.isin(pieces.parent, cut_tracklets)].min() >= MIN_PIECE
    with pytest.raises(ValidationError, match="min_piece"):
        candidate_cuts(game, min_piece=0)
    split = split_game(game)
    pieces = split.game.tracklets
    assert pieces.num_tracklets == t.num_tracklets + len(cuts) and split.cuts == len(cuts)
    assert np.array_equal(pieces.frame, t.frame) and np.array_equal(pieces.box, t.box)
    assert np.array_equal(split.parent[pieces.tracklet], t.tracklet)  # no piece spans two tracklets
    starts = pieces.bounds()[:-1]
    assert set(starts.tolist()) == set(t.bounds()[:-1].tolist()) | set(cuts.tolist())


def test_cutting_at_the_candidate_points_does_not_lower_the_ceiling_here():
    from qvision.problems.robots.splitting import ceilings

    for tracker in ("pure", "motion"):
        whole, split = ceilings(generate_game(41, GameSettings(frames=600, tracker=tracker)))
        assert split >= whole - 1e-9


def test_the_oracle_tracker_is_the_ceiling_when_it_is_the_games_own_tracker():
    """On tracker-made tracklets, the oracle tracker with the generator's own settings
    relinks the same tracks, so it scores exactly the ceiling."""
    from qvision.problems.robots.baseline import tracker_oracle
    from qvision.problems.robots.synthetic import TRACKER_MAX_AGE

    game = generate_game(43, GameSettings(frames=600, tracker="motion"))
    scorer = MPIRScorer(game)
    ceiling = scorer.score_tracklets(tracklet_truth(game))
    assert scorer.score(tracker_oracle(game, max_age=TRACKER_MAX_AGE)) == pytest.approx(ceiling, abs=1e-12)
    with pytest.raises(ValidationError, match="max_age"):
        tracker_oracle(game, max_age=-1)


@pytest.mark.parametrize("seed, settings, digest", [
    (3, dict(frames=600), "38c999b61ed8303b"),
    (8, dict(frames=600, tracker="motion", centre_team=0), "236a22ac3ba28928"),
])
def test_a_seed_names_the_game_it_always_named(seed, settings, digest):
    """The generator draws its random numbers in the order the frame-by-frame version drew
    them (the digests are of games that version made), so every seed used by the shipped
    weights, benchmarks and notes still names the same game."""
    import hashlib

    game = qvision.problems.robots.generate_game(seed, GameSettings(**settings))
    h = hashlib.sha256()
    t, g, log = game.tracklets, game.truth, game.log
    for a in (t.frame, t.tracklet, t.box, t.team_prob, g.frame, g.robot, g.box, log.times, log.robots,
              log.positions, log.fallen, log.penalties):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    assert h.hexdigest()[:16] == digest


def test_covers_of_every_frame_at_once_equal_a_loop_over_box_pairs():
    from qvision.problems.robots.synthetic import _covered_frames

    rng = np.random.default_rng(1)
    boxes = np.concatenate([rng.uniform(0, 100, (7, 5, 2)), rng.uniform(5, 40, (7, 5, 2))], axis=2)
    depth = rng.uniform(1, 10, (7, 5))
    present = rng.random((7, 5)) < 0.7
    got = _covered_frames(boxes, depth, boxes, depth, present)
    for f, i in itertools.product(range(7), range(5)):
        x, y, w, h = boxes[f, i]
        best = 0.0
        for j in range(5):
            if present[f, j] and depth[f, j] < depth[f, i] - 1e-9:
                ox, oy, ow, oh = boxes[f, j]
                inter = max(min(x + w, ox + ow) - max(x, ox), 0) * max(min(y + h, oy + oh) - max(y, oy), 0)
                best = max(best, inter / (w * h))
        assert got[f, i] == pytest.approx(best, abs=1e-12)
    assert not _covered_frames(boxes, depth, boxes[:, :0], depth[:, :0]).any()


def test_the_default_solve_certifies_its_answer_against_the_whole_optimum(problem):
    from qvision.problems.robots.pipeline import solve_certified

    windowed, _ = solve_windowed(problem, "scip", window=150, overlap=50, time_limit=30)
    robot, record = solve_certified(problem, "scip", budget=60, window=150, overlap=50)
    whole = qvision.solve(problem, solver="scip", time_limit=60)
    assert whole.result.info["status"] == "optimal"
    energy = problem.energy_of(robot)
    assert energy <= problem.energy_of(windowed) + 1e-9  # never worse than the windows' answer
    assert problem.is_valid(robot) and energy == pytest.approx(direct_energy(problem, robot), abs=1e-9)
    # the certificate: the bound is below the true optimum, and the gap measures the answer against it
    assert record["bound"] <= whole.objective + 1e-6
    assert record["gap"] == pytest.approx(0.0) if record["status"] == "optimal" else record["gap"] >= 0
    assert energy <= whole.objective + max(record["gap"], 1e-9) * abs(whole.objective) + 1e-6


def test_a_budget_too_short_to_prove_still_gives_a_valid_answer_and_its_gap():
    from qvision.plugins_api.miqp import relative_gap
    from qvision.problems.robots.pipeline import solve_certified

    game = generate_game(3, GameSettings(frames=1500, centre_team=1))
    problem = TrackletAssignment.from_costs(build_costs(game), *EQUAL_WEIGHTS)
    robot, record = solve_certified(problem, "scip", budget=4, window=300, overlap=100)
    assert problem.is_valid(robot)
    if record["status"] != "optimal":
        assert record["gap"] == pytest.approx(relative_gap(problem.energy_of(robot), record["bound"]))
        assert record["gap"] >= 0


def test_cli_solve_reports_the_certified_gap_and_refuses_a_bad_budget(tmp_path, capsys):
    folder = tmp_path / "game"
    assert main(["robots", "generate", "--out", str(folder), "--frames", "600", "--seed", "4"]) == 0
    capsys.readouterr()
    assert main(["robots", "solve", str(folder)]) == 0
    assert "certified gap" in capsys.readouterr().out
    assert main(["robots", "solve", str(folder), "--whole"]) == 0
    assert "status optimal, certified gap 0.000 %" in capsys.readouterr().out
    for bad in ("0", "soon", "-5"):
        with pytest.raises(SystemExit) as stopped:  # argparse's own exit
            main(["robots", "solve", str(folder), "--budget", bad])
        assert stopped.value.code == 2
        err = capsys.readouterr().err
        assert "--budget" in err and "Traceback" not in err
