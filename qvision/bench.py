"""``qvision bench``: solver comparison runs from a TOML spec, incremental and resumable.

A spec names problem generators with parameter grids and seeds, and solvers with their
parameters::

    output = "results/solvers.jsonl"     # relative to the spec file

    [[problems]]
    kind = "balanced-kmeans"             # a registered problem kind with generate()
    seeds = [0, 1, 2]
    grid = { points = [10, 20], clusters = [2] }

    [[solvers]]
    name = "neal"
    label = "neal-200"                   # optional; defaults to the name
    params = { num_reads = 200 }
    post = ["lagrange", "boltzmann"]     # optional post-processors
    post_params = { lagrange = { base = 0.5 } }

Every (instance × solver) pair becomes one JSON line, appended and flushed the moment it
finishes. A rerun of the same spec skips the pairs already recorded (a line cut off by a
kill is dropped first), so an interrupted run resumes without repeating or losing rows.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import QvisionError, ValidationError
from .jsonable import jsonable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["BenchSpec", "Pair", "load_spec", "run_pair", "run_bench", "read_rows", "append_row"]

OBJECTIVE_TOLERANCE = 1e-7
_SCALARS = (bool, int, float, str, type(None), np.generic)


def _scalars(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """The scalar entries of a mapping (what fits a table column), keys prefixed."""
    return {f"{prefix}{k}": v for k, v in mapping.items() if isinstance(v, _SCALARS)}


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
    def key(self) -> tuple[str, str]:
        return self.instance_id, self.label

    def row_head(self) -> dict[str, Any]:
        """The fields that identify this pair in every row, result or error."""
        return {"instance": self.instance_id, "kind": self.kind,
                "instance_params": dict(self.instance_params), "seed": self.seed,
                "solver": self.solver, "label": self.label,
                "solver_params": dict(self.solver_params)}


@dataclass
class BenchSpec:
    """A parsed benchmark spec."""

    path: Path
    output: Path
    problems: list[dict[str, Any]]
    solvers: list[dict[str, Any]]
    x: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def pairs(self) -> list[Pair]:
        """Every (instance × solver) pair, instances in grid order."""
        out = []
        for entry in self.problems:
            grid = entry.get("grid", {})
            names = sorted(grid)
            for values in itertools.product(*(grid[n] for n in names)):
                params = tuple(zip(names, (_hashable(v) for v in values)))
                for seed in entry.get("seeds", [0]):
                    for solver in self.solvers:
                        out.append(Pair(entry["kind"], params, int(seed), solver["name"],
                                        solver.get("label", solver["name"]),
                                        tuple(sorted(solver.get("params", {}).items(),
                                                     key=lambda kv: kv[0])),
                                        tuple(solver.get("post", ())),
                                        json.dumps(solver.get("post_params", {}), sort_keys=True)))
        labels = [s.get("label", s["name"]) for s in self.solvers]
        if len(set(labels)) != len(labels):
            raise ValidationError("solvers", "repeat a label", "give each solver entry a distinct label")
        return out


def _hashable(value):
    return tuple(_hashable(v) for v in value) if isinstance(value, list) else value


def load_spec(path: str | Path, output: str | Path | None = None) -> BenchSpec:
    """Read and check a benchmark spec."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ValidationError("spec", f"{path} does not exist", "give the path of a TOML spec") from None
    except tomllib.TOMLDecodeError as error:
        raise ValidationError("spec", f"{path} is not valid TOML ({error})", "fix the file") from None
    from .registry import get_postprocessor, get_problem_class, get_solver

    problems, solvers = data.get("problems", []), data.get("solvers", [])
    if not problems or not solvers:
        raise ValidationError("spec", "needs at least one [[problems]] and one [[solvers]] table",
                              "see the example in qvision/bench.py")
    for entry in problems:
        if "kind" not in entry:
            raise ValidationError("problems", "entry lacks kind", "name a registered problem kind")
        get_problem_class(entry["kind"])
    for entry in solvers:
        if "name" not in entry:
            raise ValidationError("solvers", "entry lacks name", "name a registered solver")
        get_solver(entry["name"]).resolve_parameters(entry.get("params", {}))
        for post in entry.get("post", []):
            get_postprocessor(post).resolve_parameters(entry.get("post_params", {}).get(post, {}))
    default_output = path.with_suffix(".jsonl")
    chosen = Path(output) if output else (path.parent / data["output"] if "output" in data
                                          else default_output)
    return BenchSpec(path, chosen, problems, solvers, data.get("x"),
                     {k: v for k, v in data.items() if k not in ("problems", "solvers", "output", "x")})


def run_pair(pair: Pair) -> dict[str, Any]:
    """Generate the instance, solve it, and return its row. Errors become rows too."""
    from .registry import get_problem_class
    from .solve import solve

    row = pair.row_head()
    start = time.perf_counter()
    try:
        problem = get_problem_class(pair.kind).generate(seed=pair.seed, **dict(pair.instance_params))
        solution = solve(problem, solver=pair.solver, post=list(pair.post),
                         post_params=json.loads(pair.post_params), **dict(pair.solver_params))
    except QvisionError as error:
        row.update(status="error", error=f"{type(error).__name__}: {error}",
                   wall_time=time.perf_counter() - start)
        return row
    result = solution.result
    best = result.best_index
    reads_at_best = 0
    if best is not None:
        close = np.abs(result.objectives - result.objectives[best]) <= OBJECTIVE_TOLERANCE * max(
            1.0, abs(result.objectives[best]))
        reads_at_best = int(result.num_occurrences[close & result.feasible].sum())
    row.update(
        status=result.info.get("status"), wall_time=time.perf_counter() - start,
        solver_time=result.info.get("wall_time"), objective=solution.objective,
        feasible_fraction=result.feasible_fraction, num_reads=result.num_reads,
        reads_at_best=reads_at_best, exact=result.info.get("status") == "optimal")
    # Every scalar fact the solver reported, then each post-processor's, without naming any.
    row.update({k: v for k, v in _scalars(result.info).items() if k not in row})
    if pair.post:
        row["post"] = list(pair.post)
    for name, report in solution.reports().items():
        row.update(_scalars(report, prefix=f"{name}_"))
    return jsonable(row)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows recorded so far; a final line cut off by a kill is removed from the file."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    complete = raw[: raw.rfind(b"\n") + 1]
    if len(complete) != len(raw):
        with open(path, "r+b") as handle:
            handle.truncate(len(complete))
    return [json.loads(line) for line in complete.decode().splitlines() if line.strip()]


def append_row(path: Path, row: dict[str, Any]) -> None:
    """Append one row as a JSON line, flushed to disk before returning."""
    with open(path, "a") as handle:
        handle.write(json.dumps(row) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def run_bench(spec: BenchSpec, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, fresh: bool = False) -> list[dict[str, Any]]:
    """Run every pair of ``spec`` not yet in its output file; return all rows."""
    spec.output.parent.mkdir(parents=True, exist_ok=True)
    with _exclusive(spec.output):
        return _run_locked(spec, workers, scheduler, progress, fresh)


@contextmanager
def _exclusive(output: Path):
    """Hold a lock beside the rows file, so that two runs never append to it at once."""
    import fcntl

    with open(output.with_name(output.name + ".lock"), "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise QvisionError(f"another qvision bench is writing {output}; wait for it to finish "
                               "(or stop it) before starting this one") from None
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _run_locked(spec: BenchSpec, workers, scheduler, progress, fresh) -> list[dict[str, Any]]:
    from tqdm import tqdm

    from .executors import executor

    if fresh and spec.output.exists():
        spec.output.unlink()
    rows = read_rows(spec.output)
    done = {(r["instance"], r["label"]) for r in rows}
    todo = [p for p in spec.pairs() if p.key not in done]
    bar = tqdm(total=len(todo) + len(done), initial=len(done), desc="bench", unit="pair",
               disable=not progress)
    with executor(workers, scheduler) as pool:
        for pair, row in pool.map_unordered(run_pair, todo):
            if isinstance(row, BaseException):  # not a qvision error: keep it, go on
                row = {**pair.row_head(), "status": "error",
                       "error": f"{type(row).__name__}: {row}"}
            append_row(spec.output, row)
            rows.append(row)
            bar.update(1)
    bar.close()
    return rows

