"""qvision: combinatorial problems of computer vision, declared once and solved by name.

The core commands are ``solvers``, ``problems``, ``solve`` and ``bench``; problem families
add their own through the ``register_commands(cli)`` hook (``demo``, ``track``, ...).

Exit codes: 0 success, 1 incomplete (bench pairs lost to a dead worker; rerun to retry),
2 a usage or input error (one line on stderr), 3 no feasible answer, 130 interrupted
(Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Callable, Sequence

from .errors import PluginError, QvisionError, ValidationError
from .jsonable import jsonable

__all__ = ["main", "build_parser", "CommandLine", "int_at_least", "number_at_least"]

EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INFEASIBLE, EXIT_INTERRUPTED = 1, 2, 3, 130


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse ``type`` accepting integers ``>= low`` (with a one-line refusal)."""
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is below {low}; use an integer >= {low}")
        return value
    convert.__name__ = f"integer >= {low}"
    return convert


def number_at_least(low: float, *, strict: bool = False,
                    high: float | None = None) -> Callable[[str], float]:
    """An argparse ``type`` accepting finite numbers ``>= low`` (``> low`` when strict),
    and ``<= high`` where given."""
    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not value == value or value in (float("inf"), float("-inf")) or value < low or (
                strict and value == low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text} is not a finite {convert.__name__}")
        return value
    convert.__name__ = f"number {'>' if strict else '>='} {low:g}" + (
        "" if high is None else f" and <= {high:g}")
    return convert


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows every default."""


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, with where to read more, instead of the whole usage."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class CommandLine:
    """What ``register_commands(cli)`` receives: a way to add subcommands.

    ``cli.add_command(name, handler, help=...)`` returns the command's
    :class:`argparse.ArgumentParser`; ``handler(args)`` returns the exit code.
    """

    def __init__(self, subparsers):
        self._subparsers = subparsers
        self.handlers: dict[str, Callable[[argparse.Namespace], int]] = {}
        self.owners: dict[str, str] = {}
        self.plugin = "qvision"

    def add_command(self, name: str, handler: Callable[[argparse.Namespace], int], *,
                    help: str) -> argparse.ArgumentParser:
        if name in self.handlers:
            raise PluginError(f"plugin {self.plugin!r} adds the command {name!r}, which "
                              f"{self.owners[name]!r} already provides; rename it")
        parser = self._subparsers.add_parser(name, help=help, description=help,
                                             formatter_class=_Formatter)
        assert isinstance(parser, _Parser)
        self.handlers[name] = handler
        self.owners[name] = self.plugin
        return parser


def _cmd_solvers(args) -> int:
    from .registry import get_solver, plugin_errors, solvers

    rows = []
    for name in solvers():
        cls = get_solver(name)
        ok, why = cls.availability()
        rows.append((name, cls.consumes, "available" if ok else f"unavailable: {why}", cls.summary))
    width = max((len(r[0]) for r in rows), default=6)
    print(f"{'solver':<{width}}  {'consumes':<8}  status")
    for name, consumes, status, summary in rows:
        print(f"{name:<{width}}  {consumes:<8}  {status}  — {summary}")
    if args.parameters:
        for name in solvers():
            print(f"\n{name}:")
            for key, param in get_solver(name).declared_parameters().items():
                print(f"  {key} = {param.default!r}  ({param.rule()})  {param.doc}")
    for name, why in plugin_errors().items():
        print(f"skipped plugin {name}: {why}")
    return 0


def _cmd_problems(args) -> int:
    from .registry import get_problem_class, problem_kinds

    classes = {kind: get_problem_class(kind) for kind in problem_kinds()}
    width = max((len(k) for k in classes), default=4)
    named = max((len(c.__name__) for c in classes.values()), default=5)
    print(f"{'kind':<{width}}  {'class':<{named}}  generator  module")
    for kind, cls in classes.items():
        generator = "yes" if cls.has_generator() else "no"
        print(f"{kind:<{width}}  {cls.__name__:<{named}}  {generator:<9}  {cls.__module__}")
    return 0


def _post_params(pairs: Sequence[str], post: list[str]) -> dict[str, dict]:
    from .params import parse_assignments
    from .registry import get_postprocessor

    grouped: dict[str, list[str]] = {}
    for pair in pairs:
        name, dot, rest = pair.partition(".")
        if not dot or "=" not in rest:
            raise ValidationError("--post-param", f"{pair!r} names no post-processor",
                                  "write --post-param NAME.KEY=VALUE, NAME one of the --post names")
        grouped.setdefault(name, []).append(rest)
    return {name: parse_assignments(items, get_postprocessor(name), "--post-param")
            for name, items in grouped.items()}


def _cmd_solve(args) -> int:
    from .params import parse_assignments
    from .problem import load
    from .registry import get_solver
    from .solve import solve

    params = parse_assignments(args.param or [], get_solver(args.solver))
    post = [p.strip() for p in (args.post or "").split(",") if p.strip()]
    post_params = _post_params(args.post_param or [], post)
    problem = load(args.file)
    solution = solve(problem, solver=args.solver, post=post, post_params=post_params, **params)
    output = {
        "problem": problem.kind,
        "solver": args.solver,
        "feasible": solution.feasible,
        "objective": solution.objective,
        "answer": None if solution.best is None else problem.answer_to_dict(solution.best),
        "message": solution.message,
        "post": solution.reports(),
        "info": solution.info,
    }
    print(json.dumps(jsonable(output), indent=1))
    if not solution.feasible:
        print(f"qvision: {solution.message}", file=sys.stderr)
    return 0 if solution.feasible else EXIT_INFEASIBLE


def _cmd_bench(args) -> int:
    from .bench import load_spec, run_bench
    from .bench_report import write_reports

    spec = load_spec(args.spec, output=args.output)
    rows = run_bench(spec, workers=args.workers, scheduler=args.scheduler, fresh=args.fresh)
    x = spec.x or (spec.axes[0] if spec.axes else "seed")
    report = write_reports(rows, spec.output, x, plots=not args.no_plots)
    print(report["table"])
    print(f"\nrows: {spec.output}  ({len(rows)} recorded)")
    for name, path in report["paths"].items():
        print(f"{name}: {path}")
    lost = sum(row.get("error_kind") == "infrastructure" for row in rows)
    if lost:
        print(f"qvision: {lost} pairs failed because a worker process died; run the same command "
              "again to retry them", file=sys.stderr)
        return EXIT_INCOMPLETE
    return 0


def build_parser() -> tuple[argparse.ArgumentParser, CommandLine]:
    """The parser with the core commands and every command the plugins register."""
    from . import __version__
    from .registry import hook_implementations

    parser = _Parser(prog="qvision", description=__doc__.split("\n\n")[0],
                     formatter_class=_Formatter)
    parser.add_argument("--version", action="version", version=f"qvision {__version__}")
    cli = CommandLine(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))

    solvers = cli.add_command("solvers", _cmd_solvers,
                              help="list registered solvers and whether they can run here")
    solvers.add_argument("--parameters", action="store_true",
                         help="also list every solver's parameters, defaults and rules")
    cli.add_command("problems", _cmd_problems, help="list registered problem families")

    solve = cli.add_command("solve", _cmd_solve, help="solve a problem saved with problem.to_json()")
    solve.add_argument("file", help="problem JSON file")
    solve.add_argument("--solver", required=True, help="solver name (see `qvision solvers`)")
    solve.add_argument("--param", action="append", metavar="KEY=VALUE",
                       help="solver parameter, converted by its declared type; repeat for several")
    solve.add_argument("--post", metavar="NAME[,NAME...]",
                       help="post-processors applied in order (see `qvision solvers --parameters`)")
    solve.add_argument("--post-param", action="append", metavar="NAME.KEY=VALUE",
                       help="a parameter of one of the --post post-processors")

    bench = cli.add_command("bench", _cmd_bench, help="run a solver comparison from a TOML spec")
    bench.add_argument("spec", help="benchmark spec (TOML)")
    bench.add_argument("--workers", type=int_at_least(0), default=None,
                       help="local worker processes (default: all cores; 0 runs in-process)")
    bench.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, or 'local' for a new LocalCluster")
    bench.add_argument("--output", default=None, help="rows file (default: from the spec)")
    bench.add_argument("--fresh", action="store_true",
                       help="start over: the recorded rows move to <rows>.previous")
    bench.add_argument("--no-plots", action="store_true", help="skip the PNG plot")

    for plugin, function in hook_implementations("register_commands"):
        cli.plugin = plugin
        try:
            function(cli=cli)
        except PluginError as error:
            warnings.warn(f"qvision: {error}; the command is skipped", stacklevel=2)
    cli.plugin = "qvision"
    return parser, cli


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"qvision: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code."""
    warnings.showwarning = _one_line_warning
    try:
        parser, cli = build_parser()
        args = parser.parse_args(argv)
        return cli.handlers[args.command](args)
    except KeyboardInterrupt as interrupt:  # before QvisionError: BenchInterrupted is both
        detail = f": {interrupt}" if str(interrupt) else ""
        print(f"qvision: interrupted{detail}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except QvisionError as error:
        print(f"qvision: error: {error}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
