"""The lane-assignment family's plugin: its problem, the ``viterbi`` solver, ``qvision
lanes`` and known-answer cases for the conformance kit."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from qvision.cli import int_at_least, number_at_least
from qvision.files import Output, check_outputs, staged_folder
from qvision.plugins_api.hookspecs import hookimpl

from .defaults import MAX_BLOCKS, MAX_PATHS, MAX_SAMPLES, MAX_STEPS, MAX_TRAJECTORIES

PLOTTED_TRAJECTORIES = 50  # trajectories drawn by annotate --plot


@hookimpl
def register_problems(register):
    from .model import LaneAssignment  # here, not above: `qvision --help` stays light

    register(LaneAssignment)


def _generate(args) -> int:
    from qvision.errors import ValidationError

    from .annotate import write_trajectories
    from .generator import drive_many, urban_map
    from .lanemap import write_map

    out = Path(args.out)
    if args.trajectories * args.steps > MAX_SAMPLES:
        raise ValidationError("--trajectories/--steps", f"ask for {args.trajectories * args.steps:,} samples",
                              f"generate at most {MAX_SAMPLES:,} samples in one folder (about a GiB of "
                              "JSON); write several folders with different --seed")
    check_outputs([Output("--out", out, folder=True)], force=args.force)
    world = urban_map((args.blocks, args.blocks))
    trajectories = drive_many(world, args.trajectories, seed=args.seed, steps=args.steps, noise=args.noise,
                              progress=True)
    with staged_folder(out, force=args.force) as stage:  # a failure halfway leaves no half-written folder
        write_map(stage / "map.json", world.lane_map)
        write_trajectories(stage / "trajectories.json", trajectories)
    print(f"wrote {out}: map of {world.lane_map.num_segments} segments, {len(trajectories)} trajectories "
          f"of {args.steps} samples (seed {args.seed})")
    return 0


def _annotate(args) -> int:
    from qvision.files import write_text_atomic
    from qvision.params import parse_assignments
    from qvision.plugins_api.registry import get_solver

    from .annotate import action_metrics, annotate_all, read_trajectories
    from .lanemap import read_map

    folder = Path(args.data)
    map_path = Path(args.map) if args.map else folder / "map.json"
    rows_path = Path(args.trajectories) if args.trajectories else folder / "trajectories.json"
    params = parse_assignments(args.param or [], get_solver(args.solver))
    check_outputs([Output("--out", args.out), Output("--plot", args.plot, image=True)],
                  inputs=[map_path, rows_path], force=args.force)  # before the work, not after
    lane_map = read_map(map_path)
    rows = read_trajectories(rows_path)
    problem_params = {"sigma": args.sigma, "gate": args.gate, "alpha": args.alpha}
    annotated = annotate_all(lane_map, rows, solver=args.solver, top=args.top, paths=args.paths,
                             problem_params=problem_params, **params)
    failed = [a for a in annotated if a.error]
    print(f"solver {args.solver}: {len(annotated) - len(failed)} of {len(rows)} trajectories decoded")
    if args.out:
        write_text_atomic(Path(args.out), json.dumps({"annotations": [a.to_dict() for a in annotated]}))
        print(f"annotations written to {args.out}")
    if args.plot:
        from .plot import plot_annotations

        shown = [(np.asarray(row["positions"], dtype=float), a.actions) for row, a in zip(rows, annotated)
                 if not a.error][:PLOTTED_TRAJECTORIES]
        plot_annotations(lane_map, shown, args.plot, title=f"decoded actions ({args.solver}), "
                         f"{len(shown)} of {len(rows)} trajectories")
        print(f"picture of {len(shown)} trajectories written to {args.plot}")
    if failed:
        print(f"qvision: {len(failed)} of {len(rows)} trajectories have no annotation; first: "
              f"{failed[0].id}: {failed[0].error}", file=sys.stderr)
    metrics = action_metrics([r["actions"] for r in rows], annotated)
    if metrics["trajectories"]:
        ap = metrics.get("average_precision", {})
        print(f"{metrics['trajectories']} trajectories, {metrics['steps']} samples: step accuracy "
              f"{metrics['step_accuracy']:.4f}, valid paths {metrics['valid_share']:.3f}"
              + "".join(f", AP {name} {value:.3f}" for name, value in ap.items() if value is not None))
    else:
        print(f"{len(annotated) - len(failed)} trajectories annotated (no truth in the file to score)")
    return 0 if len(failed) < len(rows) or not rows else 1


def _lanes(args) -> int:
    return {"generate": _generate, "annotate": _annotate}[args.lanes_command](args)


@hookimpl
def register_commands(cli):
    lanes = cli.add_command("lanes", _lanes, help="lane assignment and driving actions of vehicle "
                            "trajectories on a lane map (thesis ch. 2): generate data, annotate it")
    sub = cli.subcommands(lanes, "lanes_command", ("generate", "annotate"))
    gen = sub.add_parser("generate", help="write a synthetic urban map and trajectories with truth")
    gen.add_argument("--out", required=True, help="folder to create (map.json, trajectories.json)")
    gen.add_argument("--trajectories", type=int_at_least(1, MAX_TRAJECTORIES), default=100, help="how many vehicles")
    gen.add_argument("--steps", type=int_at_least(2, MAX_STEPS, why="almost three hours at 10 Hz"), default=50,
                     help="samples per trajectory (10 Hz)")
    gen.add_argument("--blocks", type=int_at_least(2, MAX_BLOCKS, why="a map of 100,000 segments"), default=3,
                     help="intersections per side of the grid")
    gen.add_argument("--noise", type=number_at_least(0.0, high=100.0), default=0.3,
                     help="position noise, metres (at most 100)")
    gen.add_argument("--seed", type=int_at_least(0), default=0, help="generator seed")
    gen.add_argument("--force", action="store_true", help="write into a non-empty folder")

    ann = sub.add_parser("annotate", help="decode lanes and actions of every trajectory; metrics with truth")
    ann.add_argument("data", nargs="?", default=".", help="folder with map.json and trajectories.json")
    ann.add_argument("--map", default=None, help="lane map JSON (default: DATA/map.json)")
    ann.add_argument("--trajectories", default=None, help="trajectory JSON (default: DATA/trajectories.json)")
    ann.add_argument("--solver", default="viterbi", help="viterbi (exact, fast) or any qvision solver")
    ann.add_argument("--param", action="append", metavar="KEY=VALUE", help="solver parameter")
    ann.add_argument("--sigma", type=number_at_least(1e-3, high=1e3),
                     default=1.0, help="emission standard deviation, metres")
    ann.add_argument("--gate", type=number_at_least(0.0, strict=True, high=1e4), default=5.0,
                     help="candidate segments within this, metres")
    ann.add_argument("--alpha", type=number_at_least(0.0, strict=True, high=1.0), default=0.001,
                     help="weight of a transition between unconnected segments, in (0, 1]")
    ann.add_argument("--top", type=int_at_least(0, MAX_PATHS), default=3,
                     help="most likely ordered action sequences to list")
    ann.add_argument("--paths", type=int_at_least(0, MAX_PATHS, why="each path is a list-Viterbi rank"),
                     default=10, help="best paths behind the sequences' and actions' probabilities (0: none)")
    ann.add_argument("--out", default=None, help="write the annotations as JSON")
    ann.add_argument("--plot", default=None,
                     help=f"save a picture of the map and the first {PLOTTED_TRAJECTORIES} trajectories "
                     "coloured by their decoded actions (.png, .pdf, .svg, .jpg)")
    ann.add_argument("--force", action="store_true", help="replace an existing --out or --plot file")


def _case(seed: int, steps: int):
    """A short generated trajectory; its optimum by enumerating every candidate path, with
    emission and transition costs worked out here from the map, not by the problem."""
    import itertools
    import math

    from qvision.testing import KnownAnswer

    from .generator import drive, urban_map
    from .model import LaneAssignment

    world = urban_map((2, 2))
    positions = drive(world, np.random.default_rng(seed), steps=steps).positions
    problem = LaneAssignment(world.lane_map, positions)
    graph, ids = world.lane_map.graph, world.lane_map.ids

    def distance(point, sid):
        line = graph.nodes[sid]["polyline"]
        best = math.inf
        for a, b in zip(line[:-1], line[1:]):
            t = min(max(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0), 1.0)
            best = min(best, float(np.linalg.norm(point - (a + t * (b - a)))))
        return best

    def weight(u, v):
        if u == v:
            return 1.0
        relation = graph.edges[u, v]["relation"] if graph.has_edge(u, v) else None
        direct = {"successor": 1.0, "predecessor": 0.5, "left": 0.3, "right": 0.3}.get(relation, 0.0)
        across = any(graph.edges[u, w]["relation"] in ("left", "right") and graph.has_edge(w, v)
                     and graph.edges[w, v]["relation"] == "successor" for w in graph[u]) or \
            any(graph.edges[u, w]["relation"] == "successor" and graph.has_edge(w, v)
                and graph.edges[w, v]["relation"] in ("left", "right") for w in graph[u])
        return max(direct, 0.3 if across else 0.0) or 0.001

    candidates = [[ids[s] for s in problem.segment[problem.step == t]] for t in range(steps)]
    emission = [[distance(positions[t], s) ** 2 / 2 + math.log(math.sqrt(2 * math.pi)) for s in c]
                for t, c in enumerate(candidates)]
    best = math.inf
    for path in itertools.product(*[range(len(c)) for c in candidates]):
        cost = sum(emission[t][k] for t, k in enumerate(path))
        cost -= sum(math.log(weight(candidates[t][path[t]], candidates[t + 1][path[t + 1]]))
                    for t in range(steps - 1))
        best = min(best, cost)
    return KnownAnswer(f"lane-assignment-{steps}-steps-seed-{seed}", problem, best)


@hookimpl
def register_known_answers(register):
    register(_case(seed=3, steps=5))
    register(_case(seed=8, steps=6))
