"""The referee-signal family's plugin: the fusion problem, a known answer, and
``qvision referee generate | recognise | fuse``."""

from __future__ import annotations

import numpy as np

from qvision.cli import int_at_least, number_at_least
from qvision.plugins_api.hookspecs import hookimpl

DOMAIN_NAMES = ("synthetic", "studio", "game", "real")  # generator.DOMAINS, without importing it
MAX_REPEATS = 1000
MAX_ROBOTS = 50
MAX_SECONDS = 3600.0
STREAM_ROBOTS, STREAM_SECONDS, DATASET_REPEATS = 5, 60.0, 2  # what generate writes unless told


@hookimpl
def register_problems(register):
    from .fusion import RefereeFusion  # here, not above: `qvision --help` stays light

    register(RefereeFusion)


def _generate(args) -> int:
    from qvision.errors import ValidationError

    from .folders import save_samples, save_stream

    # a flag of the other kind of output would be ignored: refused instead
    for flag, value, kind in (("--robots", args.robots, "streams"), ("--seconds", args.seconds, "streams"),
                              ("--repeats", args.repeats, "datasets")):
        if value is not None and (kind == "streams") != args.stream:
            fix = "add --stream" if kind == "streams" else "leave it out with --stream"
            raise ValidationError(flag, f"applies to {kind}", f"{fix}, or drop {flag}")
    if args.stream:
        if args.domain != "real":
            raise ValidationError("--domain", "applies to datasets", "leave it out with --stream "
                                  "(a stream is seen with the real domain's people and detector)")
        from .streams import generate_stream

        stream = generate_stream(args.seed, robots=STREAM_ROBOTS if args.robots is None else args.robots,
                                 seconds=STREAM_SECONDS if args.seconds is None else args.seconds)
        save_stream(stream, args.out, force=args.force, seed=args.seed)
        signals = int((np.diff(np.r_[0, stream.labels]) != 0).sum() // 2)
        print(f"wrote {args.out}: {stream.labels.size} frames, {stream.num_robots} robots, about {signals} signals")
        return 0
    from .generator import generate_domain

    samples = generate_domain(args.domain, seed=args.seed, repeats=DATASET_REPEATS if args.repeats is None else args.repeats)
    save_samples(samples, args.out, force=args.force)
    print(f"wrote {args.out}: {len(samples)} {args.domain} samples of "
          f"{len(set(samples.label.tolist()))} classes, {int(samples.hard.sum())} hard views")
    return 0


def _recogniser(path):
    from .recogniser import load_recogniser, shipped_recogniser

    return shipped_recogniser() if path is None else load_recogniser(path)


def _recognise(args) -> int:
    from .folders import load_samples
    from .recogniser import accuracy_report

    samples = load_samples(args.folder)
    probabilities = _recogniser(args.model).predict_samples(samples.keypoints)
    for name, mask in (("full", np.ones(len(samples), bool)), ("easy", ~samples.hard), ("hard", samples.hard)):
        if mask.any():
            report = accuracy_report(probabilities[mask], samples.label[mask])
            print(f"{name}: {mask.sum()} samples, accuracy {report['accuracy']:.3f}, "
                  f"gesture {report['gesture']:.3f}, direction {report['direction']:.3f}")
    return 0


def _fuse(args) -> int:
    import qvision
    from qvision.errors import ValidationError
    from qvision.params import parse_assignments
    from qvision.plugins_api.registry import get_solver

    from .folders import load_stream
    from .fusion import RefereeFusion, shipped_fusion, signal_accuracy, voted_accuracy
    from .streams import observe, step_truth

    params = parse_assignments(args.param or [], get_solver(args.solver))
    stream = load_stream(args.folder)
    if stream.num_robots < 2:
        raise ValidationError("stream", f"{args.folder} is seen by {stream.num_robots} robot",
                              "fusion needs at least 2 robots; `qvision referee recognise` scores one view")
    evidence = observe(stream, _recogniser(args.model))
    reliability, settings, _ = shipped_fusion()
    problem = RefereeFusion(evidence.probabilities, reliability.weights(evidence.viewpoints), settings)
    solution = qvision.solve(problem, solver=args.solver, **params)
    truth = step_truth(stream.labels)
    fused = signal_accuracy(solution.best.labels, truth)
    single = [signal_accuracy(p.argmax(axis=1), truth) for p in evidence.probabilities]
    alone = [signal_accuracy(qvision.solve(problem.alone(r), solver="viterbi").best.labels, truth)
             for r in range(stream.num_robots)]
    vote = voted_accuracy(evidence.probabilities, truth)
    print(f"{args.solver}: signals right {fused:.3f} fused; best single robot {max(alone):.3f} by its own chain "
          f"(robot {int(np.argmax(alone))}), {max(single):.3f} by its argmax (robot {int(np.argmax(single))}); "
          f"{vote:.3f} majority vote; steps right {float((solution.best.labels == truth).mean()):.3f}")
    return 0


_ACTIONS = {"generate": _generate, "recognise": _recognise, "fuse": _fuse}


def _referee(args) -> int:
    return _ACTIONS[args.referee_command](args)


@hookimpl
def register_commands(cli):
    ref = cli.add_command("referee", _referee, help="referee signals (thesis ch. 3): generate keypoint "
                          "data, recognise signals, fuse several robots' views")
    sub = cli.subcommands(ref, "referee_command", tuple(_ACTIONS))
    gen = sub.add_parser("generate", help="write a dataset of one domain, or a multi-robot stream")
    gen.add_argument("--out", required=True, help="folder to create")
    gen.add_argument("--domain", choices=DOMAIN_NAMES, default="real", help="which domain's samples")
    gen.add_argument("--seed", type=int_at_least(0), default=0)
    gen.add_argument("--repeats", type=int_at_least(1, MAX_REPEATS, why="each repeat is 14 classes per performer"),
                     help=f"performances of every class per performer (datasets; default {DATASET_REPEATS})")
    gen.add_argument("--stream", action="store_true", help="a referee stream seen by several robots instead")
    gen.add_argument("--robots", type=int_at_least(1, MAX_ROBOTS, why="each robot is a full video"),
                     help=f"robots that see the stream (streams; default {STREAM_ROBOTS})")
    gen.add_argument("--seconds", type=number_at_least(2.0, high=MAX_SECONDS),
                     help=f"length of the stream (streams; default {STREAM_SECONDS:g} s)")
    gen.add_argument("--force", action="store_true", help="replace an existing --out folder")
    rec = sub.add_parser("recognise", help="score the recogniser on a dataset folder (full, easy, hard)")
    rec.add_argument("folder")
    rec.add_argument("--model", default=None, help="a recogniser file (default: the shipped one)")
    fuse = sub.add_parser("fuse", help="fuse a stream's robots and score it against its truth")
    fuse.add_argument("folder")
    fuse.add_argument("--solver", default="viterbi", help="viterbi (exact, fast) or any qvision solver")
    fuse.add_argument("--param", action="append", metavar="KEY=VALUE", help="solver parameter")
    fuse.add_argument("--model", default=None, help="a recogniser file (default: the shipped one)")
