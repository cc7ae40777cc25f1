"""Benchmark specs: the TOML schema, checked whole before anything runs.

A spec names problem generators with parameter grids and seeds, and solvers with their
parameters::

    output = "results/solvers.jsonl"     # relative to the spec file
    x = "points"                         # the grid axis of the plot (default: the first)

    [[problems]]
    kind = "balanced-kmeans"             # a registered problem kind with generate()
    seeds = [0, 1, 2]
    grid = { points = [10, 20], clusters = [2] }

    [[problems]]
    files = "models/*.lp"                # or a list of globs: the user's own model files
                                         # (LP, MPS, CQM, BQM, COO, JSON QUBO), relative to the spec

    [[solvers]]
    name = "neal"
    label = "neal-200"                   # optional; defaults to the name
    params = { num_reads = 200 }
    post = ["lagrange", "boltzmann"]     # optional post-processors
    post_params = { lagrange = { base = 0.5 } }

An unknown key (a typo such as ``parms``), an empty grid axis or seed list, a grid axis the
generator does not take, or an invalid solver parameter is an error naming the key and the
closest valid one; nothing runs on a spec that does not check.
"""

from __future__ import annotations

import collections.abc
import difflib
import hashlib
import inspect
import itertools
import json
import sys
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qvision import __version__
from qvision.errors import ValidationError
from qvision.files import read_text
from qvision.plugins_api.registry import (
    get_postprocessor,
    get_problem_class,
    get_solver,
)
from qvision.program.formats import is_model_file

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["BenchSpec", "Pair", "load_spec"]

TOP_KEYS = ("output", "x", "title", "problems", "solvers")
PROBLEM_KEYS = ("kind", "seeds", "grid", "files")
FILE_KIND = "model-file"  # the kind of a pair whose instance is a user's model file
SOLVER_KEYS = ("name", "label", "params", "post", "post_params")


@dataclass(frozen=True)
class Pair:
    """One instance solved by one solver configuration."""

    kind: str
    instance_params: tuple[tuple[str, Any], ...]
    seed: int
    solver: str
    label: str
    solver_params: tuple[tuple[str, Any], ...]
    post: tuple[str, ...] = ()
    post_params: str = "{}"  # JSON, so that the pair stays hashable

    @property
    def instance_id(self) -> str:
        params = json.dumps(dict(self.instance_params), sort_keys=True)
        return f"{self.kind}{params}#seed={self.seed}"

    @property
    def config(self) -> str:
        """Digest of everything that decides this pair's row: the instance, the solver, its
        parameters, the post-processors and the qvision version. Resume is keyed by it."""
        text = json.dumps([self.instance_id, self.solver, self.label, list(self.solver_params),
                           list(self.post), self.post_params, __version__], sort_keys=True,
                          default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def row_head(self) -> dict[str, Any]:
        """The fields that identify this pair in every row, result or error."""
        return {"instance": self.instance_id, "kind": self.kind,
                "instance_params": dict(self.instance_params), "seed": self.seed,
                "solver": self.solver, "label": self.label,
                "solver_params": dict(self.solver_params), "config": self.config}


@dataclass
class BenchSpec:
    """A parsed, checked benchmark spec."""

    path: Path
    output: Path
    problems: list[dict[str, Any]]
    solvers: list[dict[str, Any]]
    x: str | None = None
    title: str | None = None

    def pairs(self) -> list[Pair]:
        """Every (instance × solver) pair, instances in grid order (model files by name)."""
        out = []
        for entry in self.problems:
            if "files" in entry:
                for path in model_files(self.path.parent, entry["files"]):
                    params = (("file", str(path)), ("sha256", _digest(path)))
                    for solver in self.solvers:
                        out.append(Pair(FILE_KIND, params, 0, solver["name"], solver.get("label", solver["name"]),
                                        tuple(sorted(solver.get("params", {}).items())),
                                        tuple(solver.get("post", ())),
                                        json.dumps(solver.get("post_params", {}), sort_keys=True)))
                continue
            grid = entry.get("grid", {})
            names = sorted(grid)
            for values in itertools.product(*(grid[n] for n in names)):
                params = tuple(zip(names, (_hashable(v) for v in values)))
                for seed in entry.get("seeds", [0]):
                    for solver in self.solvers:
                        out.append(Pair(entry["kind"], params, int(seed), solver["name"],
                                        solver.get("label", solver["name"]),
                                        tuple(sorted(solver.get("params", {}).items())),
                                        tuple(solver.get("post", ())),
                                        json.dumps(solver.get("post_params", {}), sort_keys=True)))
        return out

    @property
    def axes(self) -> list[str]:
        """Every grid axis of every problem entry, in order of first appearance."""
        return list(dict.fromkeys(k for entry in self.problems for k in entry.get("grid", {})))


def _hashable(value):
    return tuple(_hashable(v) for v in value) if isinstance(value, list) else value


_ELSEWHERE = {**{k: "a [[problems]] table" for k in PROBLEM_KEYS},
              **{k: "a [[solvers]] table" for k in SOLVER_KEYS}}


def _unknown_keys(table: dict, allowed: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            nearby = difflib.get_close_matches(key, [k for k in _ELSEWHERE if k not in allowed], n=1)
            hint = (f"did you mean {close[0]!r}? " if close else
                    f"did you mean {nearby[0]!r}, inside {_ELSEWHERE[nearby[0]]}? " if nearby else "")
            raise ValidationError(where, f"has an unknown key {key!r}",
                                  f"{hint}valid keys: {', '.join(allowed)}")


def _check_list(value: Any, where: str, what: str) -> list:
    if not isinstance(value, list) or not value:
        raise ValidationError(where, f"is {value!r}, not a non-empty list",
                              f"give at least one {what}, e.g. [1, 2]")
    return value


def _check_table(entry: Any, where: str, keys: tuple[str, ...], required: str, fix: str) -> None:
    """A table of known keys that has its required one."""
    if not isinstance(entry, dict):
        raise ValidationError(where, "is not a table", f"write it as a [[{where.split('[')[0]}]] table")
    _unknown_keys(entry, keys, where)
    if required not in entry:
        raise ValidationError(where, f"lacks {required}", fix)


_TOML_NAMES = {str: "a string", dict: "a table", int: "an integer", list: "a list"}


def _check_type(value: Any, expected: type, where: str, example: str) -> None:
    if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
        raise ValidationError(where, f"is {value!r}, not {_TOML_NAMES.get(expected, expected.__name__)}",
                              f"write it as {example}")


def model_files(folder: Path, patterns) -> list[Path]:
    """The files the globs ``patterns`` (one or a list, relative to ``folder``) match, sorted."""
    patterns = [patterns] if isinstance(patterns, str) else list(patterns)
    found = set()
    for pattern in patterns:
        path = Path(pattern)
        base, glob = (Path(path.anchor), str(path.relative_to(path.anchor))) if path.is_absolute() else (folder, pattern)
        found.update(p.resolve() for p in base.glob(glob) if p.is_file())
    return sorted(found)


def _digest(path: Path) -> str:
    """The file's content digest: a changed model is a new instance, so resume reruns it."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _check_files(entry: dict, where: str, folder: Path) -> None:

    extra = sorted(set(entry) - {"files"})
    if extra:
        raise ValidationError(where, f"has files and {extra[0]!r}",
                              "a files entry takes no kind, seeds or grid: the files are the instances")
    patterns = entry["files"]
    if isinstance(patterns, str):
        patterns = [patterns]
    if not isinstance(patterns, list) or not patterns or not all(isinstance(p, str) and p.strip() for p in patterns):
        raise ValidationError(f"{where}.files", f"is {entry['files']!r}", 'write files = "models/*.lp" or a list of globs')
    found = model_files(folder, patterns)
    if not found:
        raise ValidationError(f"{where}.files", f"{patterns!r} matches no file under {folder}",
                              "check the glob; it is relative to the spec's folder")
    for path in found:
        if not is_model_file(path):
            raise ValidationError(f"{where}.files", f"matches {path.name}, which is no model file qvision reads",
                                  "match .lp, .mps, .cqm, .bqm, .coo, .qubo or JSON QUBO files only")


def _check_problem(entry: Any, index: int, folder: Path = Path(".")) -> None:

    where = f"problems[{index}]"
    if isinstance(entry, dict) and "files" in entry:
        _check_files(entry, where, folder)
        return
    _check_table(entry, where, PROBLEM_KEYS, "kind", "name a registered problem kind (qvision problems)")
    _check_type(entry["kind"], str, f"{where}.kind", 'kind = "<a kind from qvision problems>"')
    cls = get_problem_class(entry["kind"])
    if not cls.has_generator():
        raise ValidationError(f"{where}.kind", f"{entry['kind']!r} has no instance generator",
                              "bench a kind that `qvision problems` marks with a generator")
    seeds = _check_list(entry.get("seeds", [0]), f"{where}.seeds", "seed")
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValidationError(f"{where}.seeds", f"is {seeds!r}", "use non-negative integers")
    grid = entry.get("grid", {})
    if not isinstance(grid, dict):
        raise ValidationError(f"{where}.grid", f"is {grid!r}", "write grid = { axis = [values] }")
    signature = inspect.signature(cls.generate)
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values())
    accepted = tuple(k for k in signature.parameters if k != "seed")
    for axis, values in grid.items():
        if not takes_any and axis not in accepted:
            close = difflib.get_close_matches(axis, accepted, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise ValidationError(f"{where}.grid", f"has the axis {axis!r}, which "
                                  f"{cls.__name__}.generate does not take",
                                  f"{hint}axes: {', '.join(accepted)}")
        _check_list(values, f"{where}.grid.{axis}", "value")
        declared = _declared_type(cls, axis)
        for value in values:
            _check_grid_value(value, declared, f"{where}.grid.{axis}", cls.__name__, axis)


def _declared_type(cls, axis: str):
    """The type ``cls.generate`` (or, for what it passes on, ``cls.__init__``) declares for
    ``axis``; ``None`` where it declares none."""
    for function in (cls.generate, cls.__init__):
        try:
            hints = typing.get_type_hints(function)
        except Exception:  # an annotation that does not evaluate here: no check
            continue
        if axis in hints:
            return hints[axis]
    return None


def _accepts(value: Any, declared) -> bool | None:
    """Whether a TOML value fits a declared type; ``None`` where the type is not one we read."""
    if declared is Any:
        return True
    origin = typing.get_origin(declared)
    if origin in (typing.Union, types.UnionType):
        answers = [_accepts(value, arm) for arm in typing.get_args(declared)]
        return True if any(answers) else (None if None in answers else False)
    if declared is type(None):
        return value is None
    if declared is bool:
        return isinstance(value, bool)
    if declared is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if declared is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if declared is str:
        return isinstance(value, str)
    if declared in (dict,) or origin is dict:
        return isinstance(value, dict)
    if declared in (list, tuple) or origin in (list, tuple, collections.abc.Sequence):
        return isinstance(value, list)
    return None


def _check_grid_value(value: Any, declared, where: str, owner: str, axis: str) -> None:
    if declared is None:
        return
    if _accepts(value, declared) is False:
        name = getattr(declared, "__name__", None) or str(declared).replace("typing.", "")
        raise ValidationError(where, f"has the value {value!r} ({type(value).__name__}), but "
                              f"{owner}.generate takes {axis}: {name}",
                              f"give {axis} values of that type, e.g. {axis} = [{_example(declared)}]")


def _example(declared) -> str:
    arms = typing.get_args(declared) or (declared,)
    for kind, text in ((int, "10, 20"), (float, "0.5, 1.0"), (bool, "true, false"), (str, '"a", "b"')):
        if kind in arms:
            return text
    return "..."


def _check_solver(entry: Any, index: int) -> None:

    where = f"solvers[{index}]"
    _check_table(entry, where, SOLVER_KEYS, "name", "name a registered solver (qvision solvers)")
    _check_type(entry["name"], str, f"{where}.name", 'name = "<a solver from qvision solvers>"')
    _check_type(entry.get("label", ""), str, f"{where}.label", 'label = "my-label"')
    _check_type(entry.get("params", {}), dict, f"{where}.params", "params = { key = value }")
    _check_type(entry.get("post_params", {}), dict, f"{where}.post_params",
                "post_params = { <post-processor> = { key = value } }")
    for name, table in entry.get("post_params", {}).items():
        _check_type(table, dict, f"{where}.post_params.{name}", f"{name} = {{ key = value }}")
    get_solver(entry["name"]).resolve_parameters(entry.get("params", {}))
    post = entry.get("post", [])
    if not isinstance(post, list) or not all(isinstance(p, str) for p in post):
        raise ValidationError(f"{where}.post", f"is {post!r}", 'write post = ["name", ...]')
    post_params = entry.get("post_params", {})
    unused = set(post_params) - set(post)
    if unused:
        raise ValidationError(f"{where}.post_params", f"names {sorted(unused)}, not in post",
                              "key post_params by the names listed in post")
    for name in post:
        get_postprocessor(name).resolve_parameters(post_params.get(name, {}))


def load_spec(path: str | Path, output: str | Path | None = None) -> BenchSpec:
    """Read a benchmark spec and check all of it (see the module docstring)."""
    path = Path(path)
    text = read_text(path, "spec", "give the path of a TOML spec file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValidationError("spec", f"{path} is not valid TOML ({error})", "fix the file") from None
    except RecursionError:
        raise ValidationError("spec", f"{path} is nested too deeply to read", "fix the file") from None
    _unknown_keys(data, TOP_KEYS, "spec")
    for key, example in (("output", 'output = "results/rows.jsonl"'), ("title", 'title = "..."')):
        if key in data:
            _check_type(data[key], str, key, example)
            if not data[key].strip():
                raise ValidationError(key, "is empty", f"write it as {example}, or leave it out")
    problems, solvers = data.get("problems", []), data.get("solvers", [])
    _check_type(problems, list, "problems", "[[problems]] tables")
    _check_type(solvers, list, "solvers", "[[solvers]] tables")
    if not problems or not solvers:
        raise ValidationError("spec", "needs at least one [[problems]] and one [[solvers]] table",
                              "see the example in qvision/bench/spec.py")
    for index, entry in enumerate(problems):
        _check_problem(entry, index, path.parent)
    for index, entry in enumerate(solvers):
        _check_solver(entry, index)
    labels = [s.get("label", s["name"]) for s in solvers]
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        raise ValidationError("solvers", f"repeat the label {repeated[0]!r}",
                              "give each solver entry a distinct label")
    spec = BenchSpec(path, Path(output) if output else (
        path.parent / data["output"] if "output" in data else path.with_suffix(".jsonl")),
        problems, solvers, data.get("x"), data.get("title"))
    if spec.x is not None and not isinstance(spec.x, str):
        raise ValidationError("x", f"is {spec.x!r}, not a name", 'write x = "axis", a grid axis or "seed"')
    if spec.x is not None and spec.x not in spec.axes + ["seed"]:
        raise ValidationError("x", f"is {spec.x!r}, not a grid axis",
                              f"use one of {', '.join(spec.axes + ['seed'])}")
    if spec.x not in (None, "seed"):
        lacking = [f"problems[{i}] ({p.get('kind', 'files')})" for i, p in enumerate(problems)
                   if spec.x not in p.get("grid", {})]
        if lacking:
            raise ValidationError("x", f"is {spec.x!r}, which {', '.join(lacking)} has no grid axis of",
                                  'plot along an axis every [[problems]] entry has, or x = "seed"; '
                                  "or bench the kinds in separate specs")
    return spec
