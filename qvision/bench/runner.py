"""``qvision bench``: solver comparison runs from a TOML spec, incremental and resumable.

Every (instance × solver) pair of a spec (:mod:`qvision.bench.spec`) becomes one JSON
line, appended and flushed the moment it finishes. A rerun of the same spec skips the
pairs already recorded under the same configuration (the instance, the solver, its
parameters, the post-processors and the qvision version), so an interrupted run resumes
without repeating or losing rows, and a changed spec reruns what it changed. Error rows
say what kind of error they are: ``input`` (a qvision error: a licence limit, a budget),
``crash`` (any other exception) or ``infrastructure`` (a worker died); infrastructure
failures are retried on the next run. A line that is not JSON is moved to
``<rows>.corrupt`` with its line number, and the run goes on.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from qvision.bench.spec import FILE_KIND, BenchSpec, Pair
from qvision.errors import (
    BenchInterrupted,
    OutputError,
    QvisionError,
    ValidationError,
    WorkerDiedError,
)
from qvision.executors import close_in_workers, executor
from qvision.files import (
    describe_os_error,
    numbered_backup,
    process_alive,
    write_text_atomic,
)
from qvision.jsonable import jsonable
from qvision.plugins_api.registry import get_problem_class
from qvision.program.formats import read_program
from qvision.progress import progress_bar
from qvision.solving.solve import solve

__all__ = ["run_pair", "run_bench", "read_rows", "append_row", "current_rows"]

OBJECTIVE_TOLERANCE = 1e-7
_SCALARS = (bool, int, float, str, type(None), np.generic)
RETRIED = ("infrastructure",)


def _scalars(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """The scalar entries of a mapping (what fits a table column), keys prefixed."""
    return {f"{prefix}{k}": v for k, v in mapping.items() if isinstance(v, _SCALARS)}


def error_row(pair: Pair, error: BaseException, kind: str, seconds: float | None = None) -> dict:
    """The row of a pair that ended in ``error``."""
    row = pair.row_head()
    row.update(status="error", error_kind=kind, error=f"{type(error).__name__}: {error}",
               wall_time=seconds)
    return row


def run_pair(pair: Pair) -> dict[str, Any]:
    """Generate the instance, solve it, and return its row. Qvision errors become rows too."""
    row = pair.row_head()
    start = time.perf_counter()
    try:
        if pair.kind == FILE_KIND:  # a user's model file
            problem = read_program(dict(pair.instance_params)["file"])
        else:
            problem = get_problem_class(pair.kind).generate(seed=pair.seed, **dict(pair.instance_params))
        solution = solve(problem, solver=pair.solver, post=list(pair.post),
                         post_params=json.loads(pair.post_params), **dict(pair.solver_params))
    except QvisionError as error:
        return error_row(pair, error, "input", time.perf_counter() - start)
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


def read_rows(path: Path, *, required: str = "config") -> list[dict[str, Any]]:
    """Rows recorded so far.

    A line that is not a JSON object with a ``required`` key (cut off by a kill, or
    damaged) is moved to ``<path>.corrupt`` with its line number, and the file is rewritten
    without it, atomically.
    """
    path = Path(path)
    if not path.exists():
        return []
    if path.is_dir():
        raise ValidationError("rows file", f"{path} is a folder", "give a file path for the rows")
    rows, bad = [], []
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
            row = None
        if isinstance(row, dict) and required in row:
            rows.append(row)
        else:
            bad.append((number, line))
    if bad:
        with open(path.with_name(path.name + ".corrupt"), "ab") as quarantine:
            for number, line in bad:
                quarantine.write(f"{path.name}:{number}: ".encode() + line + b"\n")
        write_text_atomic(path, "".join(json.dumps(r) + "\n" for r in rows))
        where = ", ".join(str(n) for n, _ in bad[:5]) + (" ..." if len(bad) > 5 else "")
        warnings.warn(f"{path}: line {where} is not JSON (a run killed mid-write?); moved to "
                      f"{path.name}.corrupt, and that work is redone", stacklevel=2)
    return rows


def append_row(path: Path, row: dict[str, Any]) -> None:
    """Append one row as a JSON line, synced to disk before returning. A write that fails
    (a full disk) leaves no cut line behind: the file is truncated back to where it was."""
    data = (json.dumps(row) + "\n").encode()
    handle = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        start = os.lseek(handle, 0, os.SEEK_END)
        try:
            written = 0
            while written < len(data):
                written += os.write(handle, data[written:])
            os.fsync(handle)
        except OSError as error:
            os.ftruncate(handle, start)
            raise OutputError(describe_os_error(error, path) + "; the rows recorded so far are "
                              "kept, and the same command resumes from them") from None
    finally:
        os.close(handle)


def current_rows(spec: BenchSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The latest row of every pair of ``spec`` under its current configuration."""
    wanted = {pair.config for pair in spec.pairs()}
    latest: dict[str, dict[str, Any]] = {}
    for row in rows:
        if row.get("config") in wanted:
            latest[row["config"]] = row
    return list(latest.values())


def run_bench(spec: BenchSpec, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, fresh: bool = False) -> list[dict[str, Any]]:
    """Run every pair of ``spec`` not yet recorded; return the current row of every pair.

    Raises
    ------
    BenchInterrupted
        On Ctrl-C, after the workers are stopped; the rows written so far stay.
    """
    _check_rows_file(spec.output)
    spec.output.parent.mkdir(parents=True, exist_ok=True)
    with _exclusive(spec.output):
        try:
            return _run_locked(spec, workers, scheduler, progress, fresh)
        except KeyboardInterrupt:
            raise BenchInterrupted(f"interrupted; the rows recorded so far are in {spec.output}, "
                                   "and the same command resumes from them") from None


def _check_rows_file(path: Path) -> None:
    """Refuse to append to a file this runner did not write."""
    if path.is_dir():
        raise ValidationError("--output", f"{path} is a folder", "give a file path for the rows")
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb") as handle:
        first = handle.readline()
    try:
        row = json.loads(first)
        ours = isinstance(row, dict) and {"instance", "label", "solver"} <= set(row)
    except (json.JSONDecodeError, UnicodeDecodeError):
        ours = False
    if not ours:
        raise ValidationError("--output", f"{path} exists and is not a qvision bench rows file",
                              "choose another --output, or move that file away")


@contextmanager
def _exclusive(output: Path):
    """Hold a lock beside the rows file, so that two runs never append to it at once.

    The lock is an ``flock`` held by this process alone (workers close their inherited copy
    at start); the kernel releases it when the process dies, however it dies. The file
    names the holder's PID, for the message a second run gives.
    """
    import fcntl


    lock_path = output.with_name(output.name + ".lock")
    with open(lock_path, "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            owner = lock.read().strip() or "unknown"
            raise QvisionError(f"another qvision bench (PID {owner}) is writing {output}; wait for "
                               f"it to finish, or stop it (kill {owner}), then run this again") from None
        lock.seek(0)
        previous = lock.read().strip()
        if previous and previous.isdigit() and not process_alive(int(previous)):
            warnings.warn(f"the run of PID {previous} on {output} ended without finishing; "
                          "resuming from its rows", stacklevel=3)
        lock.seek(0)
        lock.truncate()
        lock.write(str(os.getpid()))
        lock.flush()
        try:
            with close_in_workers(lock.fileno()):
                yield
        finally:
            lock.seek(0)
            lock.truncate()
            lock.flush()
            fcntl.flock(lock, fcntl.LOCK_UN)


def _run_locked(spec: BenchSpec, workers, scheduler, progress, fresh) -> list[dict[str, Any]]:

    written = []
    pairs = spec.pairs()
    with executor(workers, scheduler, jobs=len(pairs)) as pool:
        # Only once the workers are up has the run really started: a --fresh run that
        # fails before this point leaves the recorded rows where they were.
        if fresh and spec.output.exists():
            kept = numbered_backup(spec.output)
            spec.output.replace(kept)
            print(f"bench: the previous rows moved to {kept}", file=sys.stderr)
        recorded = current_rows(spec, read_rows(spec.output))
        done = {r["config"] for r in recorded if r.get("error_kind") not in RETRIED}
        todo = [p for p in pairs if p.config not in done]
        if progress:
            print(f"bench: {len(pairs)} pairs, {len(pairs) - len(todo)} recorded, {len(todo)} to run "
                  "(the bar shows the time left)", file=sys.stderr)
        with progress_bar(total=len(pairs), initial=len(pairs) - len(todo), desc="bench", unit="pair",
                  disable=not progress, leave=False) as bar:
            for pair, row in pool.map_unordered(run_pair, todo):
                if isinstance(row, WorkerDiedError):
                    row = error_row(pair, row, "infrastructure")
                elif isinstance(row, BaseException):  # not a qvision error: keep it, go on
                    row = error_row(pair, row, "crash")
                append_row(spec.output, row)
                written.append(row)
                bar.update(1)
    return current_rows(spec, recorded + written)  # a later row of a pair replaces its earlier
