"""The robot-identification family's plugin: its problem, known answers and ``qvision robots``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from qvision.cli import int_at_least, number_at_least
from qvision.errors import ValidationError
from qvision.files import Output, check_outputs, read_json
from qvision.plugins_api.hookspecs import hookimpl

from .defaults import AUTO_BUDGET, AUTO_WINDOW, CUT_COST
from .game import MAX_GAME_FRAMES, TRACKERS

# A game folder's files: a command's outputs may not replace them.
GAME_FILES = ("game.json", "log.json", "tracklets.csv", "gt.csv")


@hookimpl
def register_problems(register):
    # here, not above: `qvision --help` stays light
    from .model import TrackletAssignment

    register(TrackletAssignment)


def _weights(path):
    from .model import check_weights
    from .weights import shipped_weights

    if path is None:
        return shipped_weights()
    fix = 'give JSON like {"weights": {"loc": 0.5, ...}, "offset": -0.3}'
    data = read_json(path, "--weights", fix)
    try:
        return check_weights(data["weights"], data["offset"])
    except (KeyError, TypeError) as error:
        raise ValidationError("--weights", f"{path} is not a weights file ({type(error).__name__}: {error})",
                              'give JSON like {"weights": {"loc": 0.5, ...}, "offset": -0.3}') from None


def _generate(args) -> int:
    from .game import save_game
    from .synthetic import GameSettings, generate_game

    check_outputs([Output("--out", args.out, folder=True)], force=args.force)
    settings = GameSettings(frames=args.frames, centre_team=args.centre_team,
                            jersey_accuracy=args.jersey_accuracy, tracker=args.tracker)
    game = generate_game(args.seed, settings)
    save_game(game, args.out, force=args.force)
    print(f"wrote {args.out}: {game.num_frames} frames, {game.tracklets.num_tracklets} tracklets, "
          f"{game.log.num_robots} robots")
    return 0


def _write_boxes(path: Path, game, robot: np.ndarray) -> None:
    from qvision.files import write_text_atomic

    from .game import boxes_csv

    t = game.tracklets
    label = robot[t.tracklet]
    on = label >= 0
    write_text_atomic(path, boxes_csv(t.frame[on], label[on], t.box[on]))


def _solve(args) -> int:
    from qvision.errors import LicenceError
    from qvision.params import parse_assignments
    from qvision.plugins_api.registry import get_solver
    from qvision.progress import progress_bar

    from .game import load_game
    from .pipeline import identify

    if args.cut_cost is not None and not args.split:
        raise ValidationError("--cut-cost", "was given without --split", "add --split (the price of a cut "
                              "applies only where tracklets may be cut)")
    params = parse_assignments(args.param or [], get_solver(args.solver))
    weights, offset = _weights(args.weights)
    inputs = [Path(args.game) / name for name in GAME_FILES] + ([args.weights] if args.weights else [])
    check_outputs([Output("--out", args.out), Output("--plot", args.plot, image=True)],
                  inputs=inputs, force=args.force)  # before the solve, not after
    game = load_game(args.game)
    window = None if args.whole else (args.window or "auto")
    progress = None
    if window is not None:
        windows = game.num_frames // (args.window or AUTO_WINDOW) + 1
        progress = progress_bar(total=windows, desc="windows", unit="window", leave=False, disable=None)
    try:
        out = identify(game, solver=args.solver, weights=weights, offset=offset, window=window,
                       overlap=args.overlap, budget=args.budget, progress=progress, split=args.split,
                       cut_cost=args.cut_cost, jersey_cuts=not args.no_jersey_cuts, **params)
    except LicenceError as error:
        if args.window:
            raise
        # The general advice names other solvers; this family can also cut the model down.
        raise LicenceError(f"{error} Or keep {args.solver} and pass --window 60 --overlap 0 (time windows "
                           "small enough for the licence).") from None
    finally:
        if progress is not None:
            progress.close()
    _report(args, game, out)
    return 0


def _report(args, game, out) -> None:
    """What ``robots solve`` writes and prints of its answer."""
    solved = out.solved_game(game)
    if args.out:
        _write_boxes(Path(args.out), solved, out.robot)
        print(f"robot ids written to {args.out}")
    if args.plot:
        from .plot import plot_identification

        plot_identification(solved, out.robot, args.plot, title=f"{game.name}: {args.solver}")
        print(f"top view of the first 15 s written to {args.plot}")
    assigned = int((out.robot >= 0).sum())
    certified = "" if out.gap is None else f", certified gap {100 * out.gap:.3f} %"
    if out.jersey_cuts:
        points = "point" if out.jersey_cuts == 1 else "points"
        print(f"cut at {out.jersey_cuts} {points} where a tracklet's jersey turned to the other team")
    if args.split:
        print(f"cut at {out.pieces.cuts - out.jersey_cuts} candidate points: {len(out.robot)} pieces of "
              f"{game.tracklets.num_tracklets} tracklets; {out.pieces.cuts_used(out.robot)} cuts used")
    what = "tracklets" if out.pieces is None else "pieces"
    print(f"{args.solver}: {assigned} of {len(out.robot)} {what} assigned, {out.variables} variables, "
          f"objective {out.objective:.4f}, {out.seconds:.2f} s, status {out.status}{certified}")
    if out.mpir is not None:
        print(f"MPIR {100 * out.mpir:.2f}")
    if out.status and "time_limit" in out.status:
        print("qvision: the solver stopped at its time limit; the answer is its incumbent"
              + ("" if out.gap is None else f", within {100 * out.gap:.3f} % of the optimum") +
              ". Raise --budget (or --param time_limit=... with --whole) for a proof", file=sys.stderr)


def _baseline(args) -> int:
    from .baseline import greedy_oracle, oracle_deepsort, tracker_oracle
    from .game import load_game
    from .metrics import MPIRScorer
    from .synthetic import tracklet_truth

    game = load_game(args.game)
    if game.truth is None:
        raise ValidationError("game", f"{args.game} has no gt.csv", "the oracle baseline needs ground truth")
    truth = tracklet_truth(game)
    scorer = MPIRScorer(game)
    score = scorer.score_tracklets(greedy_oracle(game, truth, args.window))
    tracked = scorer.score(tracker_oracle(game, max_age=args.tracker_memory))
    tracks, robot = oracle_deepsort(game, args.window, max_age=args.tracker_memory)
    deepsort = MPIRScorer(tracks).score_tracklets(robot)
    print(f"oracle greedy (window {args.window} frames): MPIR {100 * score:.2f}; oracle DeepSORT (the "
          f"thesis' 5.2.9: a tracker with memory {args.tracker_memory} frames, each robot's first track "
          f"given its id, the rest matched greedily): MPIR {100 * deepsort:.2f}; oracle tracker (each track "
          f"on its majority robot): MPIR {100 * tracked:.2f}")
    return 0


def _robots(args) -> int:
    return {"generate": _generate, "solve": _solve, "baseline": _baseline}[args.robots_command](args)


@hookimpl
def register_commands(cli):
    robots = cli.add_command("robots", _robots, help="identify robots in a RoboCup game: generate a "
                             "synthetic game, solve one with any solver, score it (thesis ch. 5)")
    sub = cli.subcommands(robots, "robots_command", ("generate", "solve", "baseline"))
    gen = sub.add_parser("generate", help="write a synthetic game with ground truth")
    gen.add_argument("--out", required=True, help="game folder to create")
    gen.add_argument("--seed", type=int_at_least(0), default=0, help="game seed")
    gen.add_argument("--frames", type=int_at_least(30, MAX_GAME_FRAMES, why="almost two hours of play at 30 fps"),
                     default=5000, help="video length (30 fps)")
    gen.add_argument("--centre-team", type=int, choices=(0, 1), default=None,
                     help="a team whose robots mostly report the field centre")
    gen.add_argument("--jersey-accuracy", type=number_at_least(0.5, high=1.0), default=0.8,
                     help="jersey classifier accuracy, in [0.5, 1]")
    gen.add_argument("--tracker", choices=TRACKERS, default="pure",
                     help="pure: tracklets from the truth (never two robots); motion: a SORT-style tracker "
                          "over the boxes, which swaps robots where they cross")
    gen.add_argument("--force", action="store_true", help="write into a non-empty folder")

    sol = sub.add_parser("solve", help="assign a game's tracklets to robots; MPIR with ground truth")
    sol.add_argument("game", help="game folder (game.json, log.json, tracklets.csv, optional gt.csv)")
    sol.add_argument("--solver", default="scip", help="solver name (see qvision solvers)")
    sol.add_argument("--param", action="append", metavar="KEY=VALUE", help="solver parameter")
    sol.add_argument("--weights", default=None, help="weights JSON (default: the shipped, PSO-tuned ones)")
    how = sol.add_mutually_exclusive_group()
    how.add_argument("--window", type=int_at_least(1), default=None,
                     help="solve in windows of this many frames only (size-limited solvers, samplers)")
    sol.add_argument("--overlap", type=int_at_least(0), default=None,
                     help="look-ahead frames of each window (default: 150 for the default solve, 300 with --window)")
    how.add_argument("--whole", action="store_true",
                     help="solve the whole game at once (default: 500-frame windows, then the whole game "
                          "from their answer within --budget, with its certified gap)")
    sol.add_argument("--budget", type=number_at_least(1.0), default=AUTO_BUDGET,
                     help="seconds for the default solve (windows, then the whole game)")
    sol.add_argument("--split", action="store_true",
                     help="let the assignment cut tracklets where they overlapped another robot's box (a tracker "
                          "may have swapped identities there); each cut costs --cut-cost")
    sol.add_argument("--cut-cost", type=number_at_least(0.0), default=None,
                     help=f"price of a cut with --split, in objective units (default {CUT_COST})")
    sol.add_argument("--no-jersey-cuts", action="store_true",
                     help="keep a tracklet whole where its jersey turns to the other team (default: cut it there, "
                          "as it carries two robots)")
    sol.add_argument("--out", default=None, help="write frame,robot,box CSV of the identified boxes")
    sol.add_argument("--plot", default=None, help="save a top view of the first 15 s (.png, .pdf, .svg, .jpg)")
    sol.add_argument("--force", action="store_true", help="replace an existing --out or --plot file")

    base = sub.add_parser("baseline", help="MPIR of the oracle greedy tracklet matcher (5.2.9), of the thesis' "
                          "oracle DeepSORT (the matcher on a tracker's tracks) and of the oracle tracker (each "
                          "track on its true robot)")
    base.add_argument("game", help="game folder with gt.csv")
    base.add_argument("--window", type=int_at_least(1), default=900, help="re-identification window, frames")
    base.add_argument("--tracker-memory", type=int_at_least(0), default=30,
                      help="frames the oracle tracker keeps an unseen track (DeepSORT's 30)")


def _case(seed: int):
    """A short two-robot game cut to at most 14 variables, its optimum by enumeration of eq. 5.1."""
    import itertools

    from qvision.testing import KnownAnswer

    from .features import build_costs
    from .model import TrackletAssignment
    from .synthetic import GameSettings, generate_game
    game = generate_game(seed, GameSettings(frames=90, robots_per_team=1, false_tracklet_rate=0.5))
    weights = {"loc": 0.5, "team": 0.2, "fallen": 0.1, "duration": 0.1, "cont": 0.1}
    full = TrackletAssignment.from_costs(build_costs(game), weights, -0.4)
    problem = full.restricted(np.arange(min(full.num_tracklets, 7)), np.full(full.num_tracklets, -1))
    best = np.inf
    for robots in itertools.product(range(-1, problem.num_robots), repeat=problem.num_tracklets):
        robots = np.array(robots)
        if problem.is_valid(robots):
            best = min(best, problem.energy_of(robots))
    return KnownAnswer(f"tracklet-assignment-{seed}", problem, best)


@hookimpl
def register_known_answers(register):
    register(_case(3))
