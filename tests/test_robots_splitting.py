"""Cutting tracklets as variables of eq. 5.1 (issue 29): the pieces' program, its links and
its solve, each checked against a direct computation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.errors import ValidationError
from qvision.problems.robots import (
    GameSettings,
    MPIRScorer,
    TrackletAssignment,
    build_costs,
    generate_game,
    identify,
    save_game,
    tracklet_truth,
)
from qvision.problems.robots.splitting import jersey_cuts, split_costs
from qvision.problems.robots.weights import shipped_weights


@pytest.fixture(scope="module")
def game():
    """Tracker-made tracklets; the tests of the cut program solve them with
    ``jersey_cuts=False``, so that its candidate points are the only cuts."""
    return generate_game(41, GameSettings(frames=600, tracker="motion"))


@pytest.fixture(scope="module")
def problems(game):
    """The uncut problem, the cut one (cut cost 0.1) and the split game."""
    weights, offset = shipped_weights()
    whole = TrackletAssignment.from_costs(build_costs(game), weights, offset)
    split, costs = split_costs(game)
    cut = TrackletAssignment.from_costs(costs, weights, offset, cut_cost=0.1)
    return whole, cut, split


def direct_energy(problem, robot):
    """Eq. 5.1 with shares and links by loops over the definition."""
    total = 0.0
    for j, i in enumerate(robot):
        if i >= 0:
            unary = problem.offset + sum(problem.weights[n] * c[i, j] for n, c in problem.unary.items())
            total += (1.0 if problem.share is None else problem.share[j]) * unary
            if problem.fixed_cost is not None:
                total += problem.fixed_cost[i, j]
    for p, (j, k) in enumerate(zip(problem.pair_j, problem.pair_k)):
        if robot[j] >= 0 and robot[j] == robot[k]:
            total += sum(problem.weights[n] * c[p] for n, c in problem.pairwise.items())
    for p, q in problem.links:
        a, b = robot[p], robot[q]
        if a >= 0 and b >= 0 and a != b:
            total += problem.cut_cost
        elif (a >= 0) != (b >= 0):
            total += problem.cut_cost / 2
    return total


def random_valid(problem, rng, start=None):
    """A valid answer: random robots, or ``start`` with some pieces moved."""
    robot = np.full(problem.num_tracklets, -1) if start is None else start.copy()
    for j in rng.permutation(problem.num_tracklets)[: problem.num_tracklets // (1 if start is None else 4)]:
        old, robot[j] = robot[j], rng.integers(-1, problem.num_robots)
        if robot[j] >= 0 and not problem.is_valid(robot):
            robot[j] = old if problem.is_valid(np.where(np.arange(len(robot)) == j, old, robot)) else -1
    assert problem.is_valid(robot)
    return robot


def test_pieces_on_their_tracklets_robot_cost_what_the_tracklet_costs(problems):
    """Every answer of the uncut program is one of the cut program at the same energy."""
    whole, cut, split = problems
    assert split.cuts > 10 and len(cut.links) == split.cuts
    rng = np.random.default_rng(0)
    for _ in range(10):
        robot = random_valid(whole, rng)
        assert cut.is_valid(robot[split.parent])
        assert cut.energy_of(robot[split.parent]) == pytest.approx(whole.energy_of(robot), abs=1e-9)


def test_cut_program_energy_is_the_definition(problems):
    """Compiled program, energy_of and a loop over the definition agree where pieces of one
    tracklet sit on two robots or one is unassigned."""
    whole, cut, split = problems
    program = cut.compile()
    rng = np.random.default_rng(1)
    start = random_valid(whole, rng)[split.parent]
    for _ in range(8):
        robot = random_valid(cut, rng, start)
        z = cut.encode(robot)
        assert program.is_feasible(z)[0]
        assert program.objective(z)[0] == pytest.approx(direct_energy(cut, robot), abs=1e-9)
        assert cut.energy_of(robot) == pytest.approx(direct_energy(cut, robot), abs=1e-9)
        # the cuts an answer uses, by a loop over neighbouring pieces
        used = [k for k in range(1, len(robot))
                if split.parent[k] == split.parent[k - 1] and robot[k] != robot[k - 1]]
        assert split.used_cuts(robot).tolist() == used and split.cuts_used(robot) == len(used)
    assert split.cuts_used(robot) > 0


def test_restricted_cut_energies_add_up(problems):
    """A window's problem plus the decided pieces is eq. 5.1 of the whole, links included."""
    whole, cut, split = problems
    rng = np.random.default_rng(2)
    robot = random_valid(cut, rng, random_valid(whole, rng)[split.parent])
    keep = np.arange(cut.num_tracklets // 3, 2 * cut.num_tracklets // 3)
    assert np.isin(cut.links, keep).sum(axis=1).tolist().count(1) > 0  # links across the boundary
    fixed = robot.copy()
    fixed[keep] = -1
    sub = cut.restricted(keep, fixed)
    assert sub.energy_of(robot[keep]) + cut.energy_of(fixed) == pytest.approx(cut.energy_of(robot), abs=1e-9)
    assert direct_energy(sub, robot[keep]) == pytest.approx(sub.energy_of(robot[keep]), abs=1e-9)


def test_cut_optimum_by_enumeration_and_every_exact_solver(problems):
    """A few linked pieces: exhaustive and SCIP find the optimum of enumerating eq. 5.1."""
    _, cut, _ = problems
    first = int(cut.links[0, 0])
    keep = np.arange(first, first + 6)
    sub = cut.restricted(keep, np.full(cut.num_tracklets, -1))
    sub = TrackletAssignment(sub.teams[:3], sub.frames, {k: v[:3] for k, v in sub.unary.items()}, sub.pair_j,
                             sub.pair_k, sub.pairwise, sub.weights, sub.offset, sub.blocked[:3],
                             sub.fixed_cost[:3], sub.share, sub.links, sub.cut_cost)
    assert len(sub.links) >= 2
    best = min(sub.energy_of(np.array(r)) for r in itertools.product(range(-1, 3), repeat=sub.num_tracklets)
               if sub.is_valid(np.array(r)))
    for solver in ("exhaustive", "scip"):
        solution = qvision.solve(sub, solver=solver)
        assert solution.objective == pytest.approx(best, abs=1e-7)


def test_split_solve_never_ends_above_the_uncut_answer_and_cuts_where_it_pays(game, problems):
    whole, cut, split = problems
    uncut = identify(game, window=None, jersey_cuts=False)
    out = identify(game, window=None, split=True, cut_cost=0.1, jersey_cuts=False)
    assert out.pieces is not None and len(out.robot) == cut.num_tracklets
    assert out.objective == pytest.approx(direct_energy(cut, out.robot), abs=1e-9)
    assert out.objective <= cut.energy_of(uncut.robot[split.parent]) + 1e-9
    assert out.pieces.cuts_used(out.robot) > 0 and out.objective < cut.energy_of(uncut.robot[split.parent]) - 1e-6
    assert out.mpir > uncut.mpir  # here a swap is cut where the tracker made it
    assert out.mpir == pytest.approx(MPIRScorer(split.game).score_tracklets(out.robot))
    # a prohibitive cut cost keeps every tracklet whole: the uncut answer's MPIR
    kept = identify(game, window=None, split=True, cut_cost=100.0, jersey_cuts=False)
    assert kept.pieces.cuts_used(kept.robot) == 0 and kept.mpir == pytest.approx(uncut.mpir, abs=1e-9)


def test_split_on_pure_tracklets_never_beats_their_ceiling():
    pure = generate_game(44, GameSettings(frames=450))
    out = identify(pure, window=None, split=True)
    pieces = out.pieces.game
    assert out.mpir <= MPIRScorer(pieces).score_tracklets(tracklet_truth(pieces)) + 1e-12


def test_cut_inputs_are_refused_in_one_line(problems):
    _, cut, _ = problems
    data = cut.to_dict()
    again = TrackletAssignment.from_dict(data)
    assert np.array_equal(again.links, cut.links) and again.cut_cost == cut.cut_cost
    for change, field in [({"cut_cost": -0.1}, "cut_cost"), ({"cut_cost": float("nan")}, "cut_cost"),
                          ({"share": np.zeros(cut.num_tracklets)}, "share"),
                          ({"share": np.ones(3)}, "share"), ({"links": [[0, 0]]}, "links"),
                          ({"links": [[0, cut.num_tracklets]]}, "links")]:
        with pytest.raises(ValidationError, match=field):
            TrackletAssignment.from_dict({**data, **change})
    with pytest.raises(ValidationError, match="costs"):
        identify(generate_game(1, GameSettings(frames=60)), split=True, costs=build_costs(generate_game(1, GameSettings(frames=60))))


def test_cli_split_writes_every_piece_and_refuses_a_bad_cut_cost(tmp_path, capsys, game):
    folder = tmp_path / "g"
    save_game(game, folder)
    out = tmp_path / "ids.csv"
    assert main(["robots", "solve", str(folder), "--split", "--whole", "--no-jersey-cuts", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "candidate points" in printed and "pieces assigned" in printed
    rows = out.read_text().splitlines()[1:]
    kept = identify(game, window=None, split=True, jersey_cuts=False)
    assert len(rows) == int((kept.robot[kept.pieces.game.tracklets.tracklet] >= 0).sum())
    assert main(["robots", "solve", str(folder), "--cut-cost", "0.2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--split" in err and err.count("\n") == 0
    for bad in ("-1", "abc", "nan"):
        with pytest.raises(SystemExit) as stop:
            main(["robots", "solve", str(folder), "--split", "--cut-cost", bad])
        assert stop.value.code == 2
        assert capsys.readouterr().err.strip().count("\n") == 0


def test_oracle_deepsort_starts_every_robot_right_and_stays_below_its_tracks_ceiling(game):
    """The thesis' baseline: the tracker's first track of each robot carries its true id,
    and no matching of those tracks beats each track on its majority robot."""
    from qvision.problems.robots.baseline import (
        oracle_deepsort,
        oracle_deepsort_windows,
        tracker_oracle,
    )

    tracks, robot = oracle_deepsort(game, 300)
    truth = tracklet_truth(tracks)
    t = tracks.tracklets
    first = t.frame[t.bounds()[:-1]]
    for r in np.unique(truth[truth >= 0]):
        mine = np.flatnonzero(truth == r)
        assert robot[mine[np.argmin(first[mine])]] == r
    ceiling = MPIRScorer(game).score(tracker_oracle(game))
    assert MPIRScorer(tracks).score_tracklets(robot) <= ceiling + 1e-12
    assert MPIRScorer(tracks).score_tracklets(truth) == pytest.approx(ceiling, abs=1e-12)
    _, robots = oracle_deepsort_windows(game, (30, 300))
    assert np.array_equal(robots[300], robot) and np.array_equal(robots[30], oracle_deepsort(game, 30)[1])
    with pytest.raises(ValidationError, match="window"):
        oracle_deepsort(game, 0)


@pytest.mark.parametrize("mode", [{"window": "auto", "budget": 20}, {"window": 200, "overlap": 60}])
def test_split_in_the_default_and_windowed_solves_ends_no_worse_than_uncut(game, problems, mode):
    """The default solve (uncut in half the budget, then the cut program from it) and the
    windowed one both return valid answers of the cut program, never above the uncut
    answer's energy; the default certifies its gap."""
    _, cut, split = problems
    uncut = identify(game, jersey_cuts=False, **mode)
    out = identify(game, split=True, cut_cost=cut.cut_cost, jersey_cuts=False, **mode)
    assert cut.is_valid(out.robot)
    assert out.objective == pytest.approx(direct_energy(cut, out.robot), abs=1e-9)
    assert out.objective <= cut.energy_of(uncut.robot[split.parent]) + 1e-9
    if mode["window"] == "auto":
        assert out.gap is not None and out.gap >= 0


@pytest.mark.parametrize("text", ["frame,id,x,y,w,h,conf,p_home,p_away\n", ""])
def test_a_game_with_no_boxes_is_one_line_without_a_warning(tmp_path, capsys, text):
    folder = tmp_path / "g"
    save_game(generate_game(3, GameSettings(frames=60)), folder)
    (folder / "tracklets.csv").write_text(text)
    assert main(["robots", "solve", str(folder), "--split"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "tracklets" in err and "StringIO" not in err


def test_cost_settings_reach_the_pieces_of_a_split_solve(game):
    """``settings`` changes the costs of the tracklets and of their pieces alike: the split
    answer's objective is eq. 5.1 of the cut program built from ``split_costs`` with those
    settings; the uncut one equals a solve given those costs; giving both is one error."""
    from qvision.problems.robots.features import CostSettings

    settings = CostSettings(centre_radius=None, loc_scale=2.0)
    out = identify(game, window=None, split=True, settings=settings, jersey_cuts=False)
    cut = TrackletAssignment.from_costs(split_costs(game, settings)[1], *shipped_weights())
    assert out.objective == pytest.approx(direct_energy(cut, out.robot), abs=1e-9)
    default = TrackletAssignment.from_costs(split_costs(game)[1], *shipped_weights())
    assert not np.allclose(cut.unary_cost(), default.unary_cost())
    uncut = identify(game, window=None, settings=settings, jersey_cuts=False)
    given = identify(game, window=None, costs=build_costs(game, settings), jersey_cuts=False)
    assert uncut.objective == pytest.approx(given.objective, abs=1e-9)
    with pytest.raises(ValidationError, match="settings"):
        identify(game, costs=build_costs(game), settings=settings)


def _jersey_points_by_loops(game, change, min_piece):
    """Binary segmentation of each tracklet's first-team probability, every split tried."""
    t = game.tracklets
    points = []

    def search(rows):
        best, at = -1.0, None
        for i in range(min_piece, len(rows) - min_piece + 1):
            left, right = t.team_prob[rows[:i], 0].mean(), t.team_prob[rows[i:], 0].mean()
            score = abs(left - right) * np.sqrt(i * (len(rows) - i) / len(rows))
            if score > best:
                best, at, means = score, i, (left, right)
        if at is None or abs(means[0] - means[1]) < change or (means[0] - 0.5) * (means[1] - 0.5) >= 0:
            return
        points.append(int(rows[at]))
        search(rows[:at])
        search(rows[at:])

    for k in range(t.num_tracklets):
        search(np.flatnonzero(t.tracklet == k))
    return sorted(points)


def _drifting_jersey(game, seed):
    """The game with its jersey probabilities drifting (a random walk per tracklet)."""
    from dataclasses import replace

    from qvision.problems.robots import Tracklets

    t = game.tracklets
    rng = np.random.default_rng(seed)
    steps = rng.normal(0, 0.03, len(t.frame))
    steps[t.bounds()[:-1]] = 0.0
    walk = np.cumsum(steps)
    walk -= walk[t.bounds()[:-1]][t.tracklet]  # every tracklet's walk starts at 0
    first = np.clip(t.team_prob[:, 0] + walk, 0, 1)
    return replace(game, tracklets=Tracklets(t.frame, t.tracklet, t.box, np.column_stack([first, 1 - first])))


@pytest.mark.parametrize("drift", [None, 5, 6])
def test_jersey_cuts_are_every_split_tried_by_loops(game, drift):
    subject = game if drift is None else _drifting_jersey(game, drift)
    for change, min_piece in ((0.25, 30), (0.1, 10)):
        found = jersey_cuts(subject, change, min_piece).tolist()
        assert found == _jersey_points_by_loops(subject, change, min_piece)
    assert len(jersey_cuts(subject, 0.1, 10)) > 0
    # scores that do not sum to one (both halved) read as the same shares
    from dataclasses import replace

    from qvision.problems.robots import Tracklets

    t = subject.tracklets
    halved = replace(subject, tracklets=Tracklets(t.frame, t.tracklet, t.box, t.team_prob / 2))
    assert np.array_equal(jersey_cuts(halved), jersey_cuts(subject))
    with pytest.raises(ValidationError, match="change"):
        jersey_cuts(subject, 0.0)
    with pytest.raises(ValidationError, match="min_piece"):
        jersey_cuts(subject, 0.2, 0)


def _joined_across_teams(game):
    """``game`` with one robot's tracklet and a later one of the other team's joined into
    one (as a tracker joins two robots), and the row where the second begins."""
    from dataclasses import replace

    from qvision.problems.robots import Tracklets

    t = game.tracklets
    truth, bounds = tracklet_truth(game), t.bounds()
    team = np.where(truth >= 0, game.log.teams[np.maximum(truth, 0)], -1)
    length = np.diff(bounds)
    first, last = t.frame[bounds[:-1]], t.frame[bounds[1:] - 1]
    gap = first[None, :] - last[:, None]  # from a's end to b's start
    joinable = (team[:, None] >= 0) & (team[None, :] >= 0) & (team[:, None] != team[None, :]) & (gap > 0) \
        & (np.minimum(length[:, None], length[None, :]) >= 60)
    a, b = np.unravel_index(np.argmin(np.where(joinable, gap, np.iinfo(np.int64).max)), gap.shape)
    assert joinable[a, b]
    ids = np.where(t.tracklet == b, a, t.tracklet)
    order = np.lexsort((t.frame, ids))
    _, ids = np.unique(ids[order], return_inverse=True)
    joined = replace(game, tracklets=Tracklets(t.frame[order], ids, t.box[order], t.team_prob[order]))
    return joined, int(np.flatnonzero(order == bounds[b])[0]), (int(truth[a]), int(truth[b]))


def test_a_tracklet_joined_across_teams_is_cut_where_its_jersey_turns():
    pure = generate_game(44, GameSettings(frames=450))
    assert len(jersey_cuts(pure)) == 0  # a pure tracklet never turns team
    joined, row, (before, after) = _joined_across_teams(pure)
    assert abs(jersey_cuts(joined)[0] - row) <= 3 and len(jersey_cuts(joined)) == 1
    whole = identify(joined, window=None, jersey_cuts=False)
    out = identify(joined, window=None)
    assert out.jersey_cuts == 1 and whole.pieces is None and whole.jersey_cuts == 0
    pieces = out.pieces.game
    assert np.array_equal(out.pieces.parent[pieces.tracklets.tracklet], joined.tracklets.tracklet)
    box_robot = out.robot[pieces.tracklets.tracklet]
    cut_at = jersey_cuts(joined)[0]
    assert box_robot[cut_at - 1] == before and box_robot[cut_at] == after  # each side on its own robot
    assert out.mpir == pytest.approx(MPIRScorer(joined).score(box_robot), abs=1e-12)
    assert out.mpir > whole.mpir
    # the objective is eq. 5.1 of the cut game's tracklets
    problem = TrackletAssignment.from_costs(build_costs(pieces), *shipped_weights())
    assert out.objective == pytest.approx(direct_energy(problem, out.robot), abs=1e-9)
    # costs of the whole tracklets do not fit the cut game; those of the cut game do
    with pytest.raises(ValidationError, match="costs") as error:
        identify(joined, window=None, costs=build_costs(joined))
    assert "jersey_cuts=False" in str(error.value)
    given = identify(joined, window=None, costs=build_costs(pieces))
    assert given.objective == pytest.approx(out.objective, abs=1e-9) and given.jersey_cuts == 1
    # and with --split the pieces still name the tracklets as given
    both = identify(joined, window=None, split=True)
    assert np.array_equal(both.pieces.parent[both.pieces.game.tracklets.tracklet], joined.tracklets.tracklet)
    assert both.jersey_cuts == 1 and both.objective <= out.objective + 1e-9


def test_cli_cuts_at_jersey_changes_unless_told_not_to(tmp_path, capsys):
    joined, _, _ = _joined_across_teams(generate_game(44, GameSettings(frames=450)))
    folder = tmp_path / "g"
    save_game(joined, folder)
    out = tmp_path / "ids.csv"
    assert main(["robots", "solve", str(folder), "--whole", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "cut at 1 point where a tracklet's jersey turned" in printed and "pieces assigned" in printed
    default = identify(joined, window=None)
    assert len(out.read_text().splitlines()) - 1 == int((default.robot[default.pieces.game.tracklets.tracklet] >= 0).sum())
    assert main(["robots", "solve", str(folder), "--whole", "--no-jersey-cuts"]) == 0
    printed = capsys.readouterr().out
    assert "jersey" not in printed and "tracklets assigned" in printed
