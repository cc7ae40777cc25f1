"""qvision: combinatorial problems of computer vision, declared once and solved by name.

The core commands are ``solvers``, ``problems``, ``solve`` and ``bench``; problem families
add their own through the ``register_commands(cli)`` hook (``demo``, ``track``, ...).

Exit codes: 0 success, 1 incomplete (bench pairs lost to a dead worker, rerun to retry;
or every pair failed), 2 a usage or input error (one line on stderr), 3 no feasible answer,
4 an output could not be written (a full or read-only disk; one line naming the path),
130 interrupted (Ctrl-C), 141 the reader of the output went away (a closed pipe).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

from qvision import __version__
from qvision.errors import OutputError, PluginError, QvisionError, ValidationError
from qvision.files import Output, check_outputs, describe_os_error
from qvision.jsonable import jsonable
from qvision.lazy import lazy_module
from qvision.params import _Reject, parse_assignments
from qvision.plugins_api.problem import Problem
from qvision.plugins_api.registry import (
    get_postprocessor,
    get_problem_class,
    get_solver,
    hook_implementations,
    plugin_errors,
    problem_kinds,
    solvers,
)
from qvision.plugins_api.solver import MULTIPLIERS
from qvision.program.formats import (
    LABELS_SUFFIX,
    is_model_file,
    read_program,
    write_program,
)
from qvision.solving.loading import load
from qvision.solving.solve import solve

bench = lazy_module("qvision.bench")  # tqdm, matplotlib and the runner: for `qvision bench` only

__all__ = ["main", "build_parser", "CommandLine", "int_at_least", "number_at_least"]

EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INFEASIBLE, EXIT_OUTPUT, EXIT_INTERRUPTED, EXIT_PIPE = 1, 2, 3, 4, 130, 141


def int_at_least(low: int, high: int | None = None, *, why: str = "") -> Callable[[str], int]:
    """An argparse ``type`` accepting integers ``>= low`` (and ``<= high`` where given: a
    budget on a size knob, ``why`` saying what it protects), with a one-line refusal."""
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is below {low}; use an integer >= {low}")
        if high is not None and value > high:
            reason = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(f"{value} is above {high:,}{reason}; use an integer "
                                             f"from {low} to {high:,}")
        return value
    convert.__name__ = f"integer >= {low}" + ("" if high is None else f" and <= {high}")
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
        # A file whose name starts with '-' reads as an option: say how to pass it.
        dashed = [a for a in sys.argv[1:] if a.startswith("-") and len(a) > 1 and Path(a).exists()]
        if dashed:
            message += (f"; {dashed[0]!r} is read as an option: write ./{dashed[0]}, or put -- "
                        "before it")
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

    def subcommands(self, parser: argparse.ArgumentParser, dest: str, names: Sequence[str]):
        """Subcommands under a command (``qvision robots generate``): returns an object whose
        ``add_parser(name, help=...)`` gives a parser with defaults in its help."""
        sub = parser.add_subparsers(dest=dest, required=True, metavar="{" + ",".join(names) + "}")
        plain = sub.add_parser

        def add_parser(name: str, **kwargs):
            kwargs.setdefault("formatter_class", _Formatter)
            kwargs.setdefault("description", kwargs.get("help"))
            return plain(name, **kwargs)

        sub.add_parser = add_parser
        return sub


def _cmd_solvers(args) -> int:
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
    for name, why in plugin_errors("register_solvers").items():
        print(f"skipped plugin {name}: {why}")
    return 0


def _cmd_problems(args) -> int:
    classes = {kind: get_problem_class(kind) for kind in problem_kinds()}
    width = max((len(k) for k in classes), default=4)
    named = max((len(c.__name__) for c in classes.values()), default=5)
    print(f"{'kind':<{width}}  {'class':<{named}}  generator  module")
    for kind, cls in classes.items():
        generator = "yes" if cls.has_generator() else "no"
        print(f"{kind:<{width}}  {cls.__name__:<{named}}  {generator:<9}  {cls.__module__}")
    return 0


def _post_names(text: str | None) -> list[str]:
    """``--post a,b`` as names; an empty name (``--post ,``, ``a,,b``) is refused, not skipped."""
    if text is None:
        return []
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise ValidationError("--post", f"is {text!r}, which holds an empty name",
                              "give post-processor names separated by commas (`qvision solvers --parameters`)")
    return names


def _post_params(pairs: Sequence[str], post: list[str]) -> dict[str, dict]:
    grouped: dict[str, list[str]] = {}
    for pair in pairs:
        name, dot, rest = pair.partition(".")
        if not dot or "=" not in rest:
            raise ValidationError("--post-param", f"{pair!r} names no post-processor",
                                  "write --post-param NAME.KEY=VALUE, NAME one of the --post names")
        grouped.setdefault(name, []).append(rest)
    if grouped and not post:
        raise ValidationError("--post-param", f"names {sorted(grouped)[0]!r}, but no --post was given",
                              f"add --post {sorted(grouped)[0]} (its parameters apply only where it runs)")
    return {name: parse_assignments(items, get_postprocessor(name), "--post-param")
            for name, items in grouped.items()}


def _cmd_solve(args) -> int:
    params = parse_assignments(args.param or [], get_solver(args.solver))
    post = _post_names(args.post)
    post_params = _post_params(args.post_param or [], post)
    problem = _load_model(args.file)
    solution = solve(problem, solver=args.solver, post=post, post_params=post_params, **params)
    if not args.json:
        _print_solution(problem, solution)
        return 0 if solution.feasible else EXIT_INFEASIBLE
    output = {
        "problem": getattr(problem, "kind", "binary-program"),
        "solver": args.solver,
        "feasible": solution.feasible,
        "objective": solution.objective,
        "answer": None if solution.best is None else _answer(problem, solution),
        "message": solution.message,
        "post": solution.reports(),
        "info": solution.info,
    }
    print(json.dumps(jsonable(output), indent=1))
    if not solution.feasible:
        print(f"qvision: {solution.message}", file=sys.stderr)
    return 0 if solution.feasible else EXIT_INFEASIBLE


SHOWN_ANSWER = 300  # characters of the answer the summary shows; --json shows all


def _load_model(path: str):
    """A problem JSON (:func:`qvision.load`) or a model file (LP, MPS, CQM, BQM, COO, a
    JSON QUBO: :func:`qvision.read_program`), told apart by suffix and content."""
    return read_program(path) if is_model_file(path) else load(path)


def _answer(problem, solution) -> dict:
    """The answer as JSON data: the family's, or a bare program's labels set to 1."""
    if hasattr(problem, "answer_to_dict"):
        return problem.answer_to_dict(solution.best)
    sample = solution.result.samples[solution.result.best_index]
    return {"ones": [str(v) if not isinstance(v, (str, int)) else v
                     for v, bit in zip(solution.program.variables, sample) if bit]}


def _print_solution(problem, solution) -> None:
    """The human summary of ``qvision solve``: what was found, how, and the answer."""
    info = solution.info
    status = info.get("status", "?")
    seconds = info.get("wall_time")
    took = f", {seconds:.2f} s" if isinstance(seconds, (int, float)) else ""
    print(f"{solution.message}; status {status}{took}")
    for name, report in solution.reports().items():
        facts = ", ".join(f"{k} {_short(v)}" for k, v in report.items()
                          if isinstance(v, (bool, int, float, str)))
        print(f"{name}: {facts}")
    if solution.best is not None:  # (without one, the first line said why; the exit code is 3)
        answer = json.dumps(jsonable(_answer(problem, solution)))
        cut = answer if len(answer) <= SHOWN_ANSWER else answer[:SHOWN_ANSWER] + " ... (--json for all)"
        print(f"answer: {cut}")


def _short(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


EXPORT_FORMATS = ("lp", "mps", "cqm", "bqm")


def _cmd_export(args) -> int:
    from pathlib import Path

    source = Path(args.file)
    if args.out is not None and not args.out.strip():
        raise ValidationError("--out", "is empty", "give --out a file path, or leave it out for the default name")
    out = Path(args.out) if args.out else source.with_suffix(f".{args.to}")
    labels = out.with_name(out.name + LABELS_SUFFIX)
    check_outputs([Output("--out", out), Output("--out", labels)], inputs=[source], force=args.force)
    model = _load_model(args.file)
    program = model.compile() if isinstance(model, Problem) else model
    multipliers = None
    if args.multipliers is not None and args.to != "bqm":
        raise ValidationError("--multipliers", f"were given for a {args.to} file, which keeps the "
                              "constraints as rows and has no penalty", "leave them out, or use --to bqm")
    if args.multipliers is not None:
        try:
            multipliers = MULTIPLIERS.parse(args.multipliers)
        except _Reject:
            raise ValidationError("--multipliers", f"is {args.multipliers!r}", f"use {MULTIPLIERS.rule()}") from None
    if isinstance(multipliers, str):  # 'auto' or 'provable': the provable bound
        multipliers = None
    written, mapping = write_program(program, out, format=args.to, multipliers=multipliers)
    print(f"wrote {written} ({program.num_variables} variables, {len(program.constraint_names)} "
          f"constraints) and {mapping}")
    return 0


def _cmd_bench(args) -> int:
    if args.output is not None and not args.output.strip():  # before report paths are derived from it
        raise ValidationError("--output", "is empty", "give --output a rows file path, or leave it out")
    spec = bench.load_spec(args.spec, output=args.output)
    flag = "--output" if args.output is not None else "output (of the spec)"
    outputs = [Output(flag, args.output if args.output is not None else spec.output)] + [
        Output(f"{name} report", path) for name, path in bench.report_paths(spec.output).items()
        if name != "plot" or not args.no_plots]
    # The rows file is appended to (that is how a run resumes); the reports are rewritten.
    check_outputs(outputs, inputs=[spec.path], force=True)
    rows = bench.run_bench(spec, workers=args.workers, scheduler=args.scheduler, fresh=args.fresh)
    x = spec.x or (spec.axes[0] if spec.axes else "seed")
    report = bench.write_reports(rows, spec.output, x, plots=not args.no_plots)
    print(report["table"])
    print(f"\nrows: {spec.output}  ({len(rows)} recorded)")
    for name, path in report["paths"].items():
        print(f"{name}: {path}")
    failed = [row for row in rows if row.get("status") == "error"]
    reasons = Counter(str(row.get("error", "?")) for row in failed)
    for reason, count in reasons.most_common(10):
        print(f"qvision: {count} pair{'s' if count > 1 else ''} failed: {reason}", file=sys.stderr)
    if len(reasons) > 10:
        print(f"qvision: and {len(reasons) - 10} other errors; see the error field of {spec.output}",
              file=sys.stderr)
    lost = sum(row.get("error_kind") == "infrastructure" for row in rows)
    if lost:
        print(f"qvision: {lost} pairs failed because a worker process died; run the same command "
              "again to retry them", file=sys.stderr)
        return EXIT_INCOMPLETE
    if rows and len(failed) == len(rows):
        print(f"qvision: error: every one of the {len(rows)} pairs failed (reasons above); fix the "
              "spec and run again", file=sys.stderr)
        return EXIT_INCOMPLETE
    return 0


def build_parser() -> tuple[argparse.ArgumentParser, CommandLine]:
    """The parser with the core commands and every command the plugins register."""
    parser = _Parser(prog="qvision", description=__doc__.split("\n\n")[0],
                     formatter_class=_Formatter)
    parser.add_argument("--version", action="version", version=f"qvision {__version__}")
    cli = CommandLine(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))

    solvers = cli.add_command("solvers", _cmd_solvers,
                              help="list registered solvers and whether they can run here")
    solvers.add_argument("--parameters", action="store_true",
                         help="also list every solver's parameters, defaults and rules")
    cli.add_command("problems", _cmd_problems, help="list registered problem families")

    solve = cli.add_command("solve", _cmd_solve, help="solve a problem saved with problem.to_json(), "
                            "or a binary model file (.lp, .mps, .cqm, .bqm, .coo, JSON QUBO)")
    solve.add_argument("file", help="problem JSON or model file")
    solve.add_argument("--solver", required=True, help="solver name (see `qvision solvers`)")
    solve.add_argument("--param", action="append", metavar="KEY=VALUE",
                       help="solver parameter, converted by its declared type; repeat for several")
    solve.add_argument("--post", metavar="NAME[,NAME...]",
                       help="post-processors applied in order (see `qvision solvers --parameters`)")
    solve.add_argument("--post-param", action="append", metavar="NAME.KEY=VALUE",
                       help="a parameter of one of the --post post-processors")
    solve.add_argument("--json", action="store_true",
                       help="print everything (answer, info, post-processor reports) as JSON")

    export = cli.add_command("export", _cmd_export, help="write a problem's binary program as an "
                             "LP, MPS, CQM or BQM file (labels made valid, their mapping beside it)")
    export.add_argument("file", help="problem JSON or model file")
    export.add_argument("--to", required=True, choices=EXPORT_FORMATS, help="the format to write")
    export.add_argument("--out", default=None, help="the file to write (default: FILE with the "
                        "format's suffix)")
    export.add_argument("--multipliers", default=None, metavar="VALUE",
                        help="penalty multipliers of a --to bqm export (default: provable)")
    export.add_argument("--force", action="store_true", help="overwrite an existing file")

    bench = cli.add_command("bench", _cmd_bench, help="run a solver comparison from a TOML spec")
    bench.add_argument("spec", help="benchmark spec (TOML)")
    bench.add_argument("--workers", type=int_at_least(0), default=None,
                       help="local worker processes (default: all cores; 0 runs in-process)")
    bench.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, or 'local' for a new LocalCluster")
    bench.add_argument("--output", default=None, help="rows file (default: from the spec)")
    bench.add_argument("--fresh", action="store_true",
                       help="start over: once the run has started, the recorded rows move to "
                       "<rows>.previous (then .previous.2, ...: none is overwritten)")
    bench.add_argument("--no-plots", action="store_true", help="skip the PNG plot")

    for plugin, function in hook_implementations("register_commands"):
        cli.plugin = plugin
        try:
            function(cli=cli)
        except PluginError as error:
            warnings.warn(f"qvision: {error}; the command is skipped", stacklevel=2)
        except Exception as error:  # noqa: BLE001 - a broken plugin must not take --help down
            reason = f"plugin {plugin!r} failed to add its commands ({type(error).__name__}: {error})"
            warnings.warn(f"qvision: {reason}; they are skipped", stacklevel=2)
            for name, owner in cli.owners.items():
                if owner == plugin:  # what it added before failing says so when run
                    cli.handlers[name] = _broken_command(reason)
    cli.plugin = "qvision"
    return parser, cli


def _broken_command(reason: str) -> Callable[[argparse.Namespace], int]:
    def handler(args: argparse.Namespace) -> int:
        raise PluginError(f"{reason}; reinstall or remove that plugin")
    return handler


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    _say(f"qvision: warning: {message}")


def _tolerant_streams() -> None:
    """A terminal or pipe that cannot encode a character gets a replacement, not a traceback."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="replace")
            except (ValueError, OSError):  # pragma: no cover - a stream that cannot change
                pass


def _say(line: str) -> None:
    """An error line on stderr, on its own line even when a progress bar was drawn there."""
    clear = "\r\x1b[K" if getattr(sys.stderr, "isatty", lambda: False)() else ""
    print(f"{clear}{line}", file=sys.stderr)


def _quiet_pipe() -> int:
    """The reader of stdout went away (``qvision solvers | head -1``): end quietly, as
    ``yes | head`` does, instead of a BrokenPipeError at exit."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout without a descriptor
        pass
    return EXIT_PIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code."""
    warnings.showwarning = _one_line_warning
    _tolerant_streams()
    arguments = sys.argv[1:] if argv is None else list(argv)
    try:
        if arguments in (["--version"], ["-V"]):  # without loading a single plugin
            print(f"qvision {__version__}")
            return 0
        parser, cli = build_parser()
        args = parser.parse_args(arguments)
        code = cli.handlers[args.command](args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers below
        return code
    except KeyboardInterrupt as interrupt:  # before QvisionError: BenchInterrupted is both
        detail = str(interrupt)
        _say(f"qvision: {detail}" if detail.startswith("interrupted") else
             f"qvision: interrupted{': ' + detail if detail else ''}")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return _quiet_pipe()
    except QvisionError as error:
        _say(f"qvision: error: {error}")
        return EXIT_OUTPUT if isinstance(error, OutputError) else EXIT_USAGE
    except RecursionError:
        _say("qvision: error: an input is nested too deeply to read; give a flatter file")
        return EXIT_USAGE
    except OSError as error:  # a write that failed outside qvision's own writers
        _say(f"qvision: error: {describe_os_error(error, verb='read or write')}")
        return EXIT_OUTPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
