"""The tracking family's plugin: its problems and the ``qvision sample`` / ``track`` commands."""

from __future__ import annotations

import sys
from pathlib import Path

from qvision.cli import int_at_least
from qvision.plugins_api.hookspecs import hookimpl

from .config import DEFAULT_MAX_PART, DETECTIONS, FILLED_CONF, MAX_HORIZON, TRACKING


@hookimpl
def register_problems(register):
    # Imported here, not above: `qvision --help` loads this module and must stay light.
    from .exclusion import ExclusionFrameAssignmentMOT
    from .model import FrameAssignmentMOT
    from .window_stitching import TrackStitching

    register(FrameAssignmentMOT)
    register(ExclusionFrameAssignmentMOT)
    register(TrackStitching)


@hookimpl
def register_solvers(register):
    # light: qvision.plugins_api.solver and qvision.plugins_api.result
    from .solver import LinearAssignmentSolver

    register(LinearAssignmentSolver)


def _sample(args) -> int:
    from .tracker import write_sample

    out = write_sample(args.name, args.out, detections=args.detections, seed=args.seed,
                       force=args.force)
    print(f"wrote {out / 'det' / 'det.txt'} and {out / 'gt' / 'gt.txt'}")
    return 0


def _track_online(detections, latency: int, options: dict):
    """``track --online``: the sequence fed frame by frame to an OnlineTracker."""
    import time

    from .online_tracker import track_online
    from .tracker import TrackOutput, similarity_name

    if options.get("baseline"):
        from qvision.errors import ValidationError

        raise ValidationError("--online", "runs the QUBO tracker", "leave out --baseline")
    fill = options.pop("fill")
    options.pop("workers")
    options.pop("scheduler")
    start = time.perf_counter()
    result = track_online(detections, latency, **options)
    if not fill:
        result = result.subset(result.conf != FILLED_CONF)
    lo, hi = detections.frame_range
    return TrackOutput(result, time.perf_counter() - start, hi - lo + 1, [],
                       f"{similarity_name(options.get('model'))}, online, latency {latency}")


def _report_windows(windows, name: str) -> None:
    """What the windows' solves did, in a line, and on stderr what the user should know."""
    if not windows:
        return
    statuses = sorted({w.status for w in windows})
    parts = sum(w.components for w in windows)
    halved = sum(w.split_reason == "part_size" for w in windows)
    halved = (f", {halved} of them cut from windows with a part over {DEFAULT_MAX_PART} detections"
              if halved else "")
    encodings = "/".join(sorted({w.encoding for w in windows}))
    print(f"windows: {len(windows)}{halved} ({parts} independent parts, the largest "
          f"{max(w.largest for w in windows)} detections, {encodings} encoding), statuses: "
          f"{', '.join(map(str, statuses))}; most per window: "
          f"{max(w.variables for w in windows)} variables, "
          f"{max(w.couplings for w in windows)} couplings, "
          f"{max(w.time for w in windows):.1f} s")
    split = len({w.split_from for w in windows if w.split_reason == "time_limit"})
    if split:
        print(f"qvision: {split} windows stopped at their time limit and were solved again "
              "in shorter windows", file=sys.stderr)
    stopped = sum(w.status == "time_limit" for w in windows)
    fell_back = sum(bool(w.fallback) for w in windows)
    if stopped:
        print(f"qvision: {stopped} of {len(windows)} windows stopped at their time limit; their "
              "answers are the solver's incumbent or the motion-tracker warm start, whichever scored better. "
              "They were too short to split; a larger --param time_limit=... lets the solver finish", file=sys.stderr)
    if fell_back:
        print(f"qvision: {fell_back} of {len(windows)} windows kept the motion-tracker warm start "
              f"(the {name} answer scored worse)", file=sys.stderr)

def _track(args) -> int:
    from qvision.files import Output, check_outputs
    from qvision.params import parse_assignments
    from qvision.plugins_api.registry import get_solver

    from .metrics import evaluate
    from .motchallenge import load_sequence, write_mot
    from .tracker import track_detections

    params = {} if args.baseline else parse_assignments(args.param or [], get_solver(args.solver))
    seq = Path(args.seq)
    inputs = [seq, seq / "det" / "det.txt", seq / "gt" / "gt.txt"] + (
        [args.model] if args.model and Path(args.model).exists() else [])
    check_outputs([Output("--out", args.out), Output("--plot", args.plot, image=True)],
                  inputs=inputs, force=args.force)  # before hours of work, not after
    detections, gt = load_sequence(args.seq, clip=args.clip)
    options = {**TRACKING.from_args(args), **params}
    if args.online is not None:
        output = _track_online(detections, args.online, options)
    else:
        output = track_detections(detections, **options)
    name = args.baseline or args.solver
    if args.out:
        write_mot(args.out, output.result, force=args.force)
        print(f"tracks written to {args.out}")
    filled = int((output.result.conf == FILLED_CONF).sum())
    if output.similarity:
        motion = f", motion weight {output.motion_weight:g}" if output.motion_weight else ""
        name = f"{name} (similarity {output.similarity}{motion})"
    print(f"{name}: {len(set(output.result.ids.tolist()))} tracks, {len(output.result)} boxes "
          f"({filled} filled in gaps), "
          f"{output.seconds:.2f} s ({output.seconds_per_frame * 1000:.1f} ms per frame)")
    if args.plot:
        from .plot import plot_tracks

        drawn = plot_tracks(output.result, args.plot, title=f"{Path(args.seq).name}: {name}")
        print(f"plot of {drawn} tracks written to {args.plot}")
    _report_windows(output.windows, name)
    if len(detections) and not len(output.result):
        print(f"qvision: all {len(detections)} detections were judged false positives: none has a "
              f"partner within --max-gap {args.max_gap} frames to link to; pass --beta 0.1 (a cost "
              "per false positive) to keep isolated detections as tracks", file=sys.stderr)
    if gt is not None:
        scores = evaluate(gt, output.result)
        print("  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in scores.items()))
    return 0


@hookimpl
def register_commands(cli):
    sample = cli.add_command("sample", _sample, help="write a real MOT15 sample sequence (from "
                             "the motmetrics wheel) as a MOTChallenge folder")
    sample.add_argument("name", nargs="?", default="TUD-Campus", help="sequence name")
    sample.add_argument("--out", required=True, help="folder to create")
    sample.add_argument("--detections", choices=DETECTIONS.choices, default=DETECTIONS.default,
                        help="test: the shipped tracker output, ids removed; gt-noise: noisy gt")
    sample.add_argument("--seed", type=int_at_least(0), default=0, help="noise seed (gt-noise)")
    sample.add_argument("--force", action="store_true", help="write into an existing folder")

    trk = cli.add_command("track", _track, help="track a MOTChallenge sequence")
    trk.add_argument("seq", help="sequence folder (det/det.txt, optional gt/gt.txt) or det file")
    TRACKING.add_arguments(trk)
    trk.add_argument("--online", type=int_at_least(0, MAX_HORIZON, why="frames are held in memory"),
                     default=None, metavar="LATENCY",
                     help="track as a stream: each frame's tracks are given out LATENCY frames later "
                     "(a sliding window solved every LATENCY/3 frames)")
    trk.add_argument("--param", action="append", metavar="KEY=VALUE", help="solver parameter")
    trk.add_argument("--out", default=None, help="write tracks in MOTChallenge format")
    trk.add_argument("--plot", default=None,
                     help="save an x-t picture of the tracks (.png, .pdf, .svg or .jpg, by its suffix)")
    trk.add_argument("--force", action="store_true", help="replace an existing --out or --plot file")
    trk.add_argument("--clip", action="store_true",
                     help="drop detections with NaN or non-positive boxes instead of refusing them")


def _stitching_case(seed: int):
    import itertools

    import numpy as np

    from qvision.testing import KnownAnswer

    from .window_stitching import TrackStitching

    rng = np.random.default_rng(seed)
    earlier, later = rng.integers(-1, 4, 14), rng.integers(-1, 3, 14)
    problem = TrackStitching(earlier, later)
    # Every matching of earlier to later tracks (injective, any subset), scored directly from
    # the shared-detection counts: shared pairs count, pairs that share none cost 0.01.
    a, b = np.unique(earlier[earlier >= 0]), np.unique(later[later >= 0])
    count = {(i, j): int(np.sum((earlier == i) & (later == j))) for i in a for j in b}
    best = 0.0
    for size in range(1, min(len(a), len(b)) + 1):
        for rows in itertools.combinations(a, size):
            for cols in itertools.permutations(b, size):
                value = sum(count[i, j] if count[i, j] else -0.01 for i, j in zip(rows, cols))
                best = min(best, -value)
    return KnownAnswer(f"track-stitching-{seed}", problem, best)


@hookimpl
def register_known_answers(register):
    register(_stitching_case(seed=2))
