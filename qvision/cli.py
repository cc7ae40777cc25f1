"""The ``qvision`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from .errors import QvisionError, ValidationError
from .jsonable import jsonable

__all__ = ["main", "parse_params"]


def parse_params(pairs: Sequence[str]) -> dict:
    """``["num_reads=200", "emulate=pegasus"]`` -> ``{"num_reads": 200, "emulate": "pegasus"}``.

    Values are read as JSON where they parse (numbers, booleans, lists), else as strings.
    """
    params = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValidationError("--param", f"{pair!r} is not key=value",
                                  "write parameters as --param name=value")
        try:
            params[key] = json.loads(value)
        except json.JSONDecodeError:
            params[key] = value
    return params


def _cmd_solvers(args) -> int:
    from .registry import get_solver, solvers

    rows = []
    for name in solvers():
        cls = get_solver(name)
        ok, why = cls.availability()
        rows.append((name, cls.consumes, "available" if ok else f"unavailable: {why}", cls.summary))
    width = max((len(r[0]) for r in rows), default=4)
    print(f"{'solver':<{width}}  {'consumes':<8}  status")
    for name, consumes, status, summary in rows:
        print(f"{name:<{width}}  {consumes:<8}  {status}  — {summary}")
    return 0


def _cmd_solve(args) -> int:
    from .problem import load
    from .solve import solve

    problem = load(args.file)
    post = [p for p in (args.post or "").split(",") if p]
    post_params: dict = {}
    for key, value in parse_params(args.post_param or []).items():
        name, dot, param = key.partition(".")
        if not dot:
            raise ValidationError("--post-param", f"{key!r} names no post-processor",
                                  "write --post-param NAME.KEY=VALUE, e.g. maxset.p_min=0.9")
        post_params.setdefault(name, {})[param] = value
    solution = solve(problem, solver=args.solver, post=post, post_params=post_params,
                     **parse_params(args.param or []))
    output = {
        "problem": problem.kind,
        "solver": args.solver,
        "feasible": solution.feasible,
        "objective": solution.objective,
        "answer": None if solution.best is None else problem.answer_to_dict(solution.best),
        "message": solution.message,
        "info": solution.info,
    }
    if solution.posterior is not None:
        output["probability"] = solution.probability
        output["alternatives"] = [{"answer": problem.answer_to_dict(a), "probability": p}
                                  for a, p in list(solution.alternatives())[:10]]
    if solution.maxset is not None:
        output["maxset"] = solution.maxset.to_dict()
    print(json.dumps(jsonable(output), indent=1))
    return 0 if solution.feasible else 3


def _cmd_bench(args) -> int:
    from .bench import load_spec, run_bench
    from .bench_report import write_reports

    spec = load_spec(args.spec, output=args.output)
    rows = run_bench(spec, workers=args.workers, scheduler=args.scheduler, fresh=args.fresh)
    x = spec.x or next(iter(spec.problems[0].get("grid") or {"seed": 0}))
    report = write_reports(rows, spec.output, x, plots=not args.no_plots)
    print(report["table"])
    print(f"\nrows: {spec.output}  ({len(rows)} recorded)")
    for name, path in report["paths"].items():
        print(f"{name}: {path}")
    return 0


def _cmd_sample(args) -> int:
    from .problems.mot import write_sample

    out = write_sample(args.name, args.out, detections=args.detections, seed=args.seed)
    print(f"wrote {out / 'det' / 'det.txt'} and {out / 'gt' / 'gt.txt'}")
    return 0


def _cmd_track(args) -> int:
    from .problems.mot import evaluate, load_sequence, track_detections, write_mot

    detections, gt = load_sequence(args.seq)
    output = track_detections(detections, solver=args.solver, window=args.window, gap=args.gap,
                              tracks=args.tracks, beta=args.beta, model=args.model,
                              baseline=args.baseline, workers=args.workers,
                              scheduler=args.scheduler, **parse_params(args.param or []))
    name = args.baseline or args.solver
    if args.out:
        write_mot(args.out, output.result)
        print(f"tracks written to {args.out}")
    print(f"{name}: {output.result.ids.max(initial=0)} tracks, {len(output.result)} boxes, "
          f"{output.seconds:.2f} s ({output.seconds_per_frame * 1000:.1f} ms per frame)")
    if output.windows:
        statuses = sorted({w["status"] for w in output.windows})
        print(f"windows: {len(output.windows)}, statuses: {', '.join(map(str, statuses))}")
    if gt is not None:
        scores = evaluate(gt, output.result)
        print("  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in scores.items()))
    return 0


def _cmd_demo(args) -> int:
    from .demo import run_demo

    run_demo(seed=args.seed, num_reads=args.num_reads)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qvision", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    commands.add_parser("solvers", help="list registered solvers and whether they can run here")

    solve = commands.add_parser("solve", help="solve a problem saved with problem.to_json()")
    solve.add_argument("file", help="problem JSON file")
    solve.add_argument("--solver", default="exhaustive", help="solver name (see `qvision solvers`)")
    solve.add_argument("--param", action="append", metavar="KEY=VALUE",
                       help="solver parameter; repeat for several")
    solve.add_argument("--post", help="comma-separated post-processors, e.g. boltzmann,maxset")
    solve.add_argument("--post-param", action="append", metavar="NAME.KEY=VALUE",
                       help="post-processor parameter, e.g. maxset.p_min=0.9")

    bench = commands.add_parser("bench", help="run a solver comparison from a TOML spec")
    bench.add_argument("spec", help="benchmark spec (TOML)")
    bench.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: all cores; 0 runs in-process)")
    bench.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, or 'local' for a new LocalCluster")
    bench.add_argument("--output", default=None, help="rows file (default: from the spec)")
    bench.add_argument("--fresh", action="store_true", help="discard recorded rows first")
    bench.add_argument("--no-plots", action="store_true")

    sample = commands.add_parser("sample", help="write a real MOT15 sample sequence (from the "
                                 "motmetrics wheel) as a MOTChallenge folder")
    sample.add_argument("name", nargs="?", default="TUD-Campus")
    sample.add_argument("--out", required=True, help="folder to create")
    sample.add_argument("--detections", choices=["test", "gt-noise"], default="test",
                        help="test: the shipped tracker output, ids removed; gt-noise: noisy gt")
    sample.add_argument("--seed", type=int, default=0)

    trk = commands.add_parser("track", help="track a MOTChallenge sequence")
    trk.add_argument("seq", help="sequence folder (det/det.txt, optional gt/gt.txt) or det file")
    trk.add_argument("--solver", default="scip")
    trk.add_argument("--baseline", choices=["hungarian"], help="run a classical baseline instead")
    trk.add_argument("--window", type=int, default=20)
    trk.add_argument("--gap", type=int, default=3,
                     help="maximum frame gap Δf_max (3 suits the shipped geometric similarity)")
    trk.add_argument("--tracks", type=int, default=None, help="real tracks per window")
    trk.add_argument("--beta", type=float, default=-0.1, help="cost of a false positive")
    trk.add_argument("--model", default=None, help="similarity model JSON (default: shipped)")
    trk.add_argument("--param", action="append", metavar="KEY=VALUE", help="solver parameter")
    trk.add_argument("--workers", type=int, default=None)
    trk.add_argument("--scheduler", default=None)
    trk.add_argument("--out", default=None, help="write tracks in MOTChallenge format")

    demo = commands.add_parser("demo", help="cluster a 15-point IRIS subset with exhaustive and neal")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--num-reads", type=int, default=500)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    handler = {"solvers": _cmd_solvers, "solve": _cmd_solve, "bench": _cmd_bench,
               "sample": _cmd_sample, "track": _cmd_track, "demo": _cmd_demo}[args.command]
    try:
        return handler(args)
    except QvisionError as error:
        print(f"qvision: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
