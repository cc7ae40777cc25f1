"""A digest of what qvision answers, to compare two commits' behaviour (an A/B of a redesign).

Seeded solves of every generated problem kind by every solver that takes it (samples,
energies, objectives, feasibility and ``info`` without timings), the conformance kit's
known-answer programs, post-processor chains, and the CLI's outputs: ``qvision track`` on
both TUD sequences at the defaults, ``--online 30`` and ``--solver neal``, ``robots
solve``, ``lanes annotate`` and ``referee fuse``. Every item is written as one line of its
SHA-256 to ``OUT/digest.txt`` and the outputs themselves under ``OUT/``; two runs are the
same behaviour where ``diff`` finds the digests equal.

    python benchmarks/behaviour_digest.py OUT [--quick]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

TIMING_KEYS = {"wall_time", "compile_time", "time", "solve_time", "timing", "timings", "runtime",
               "sample_time", "embedding_time", "solve_seconds"}


def _clean(value):
    """``value`` as JSON data without timings (which differ between any two runs)."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()
                if str(k) not in TIMING_KEYS and not str(k).endswith(("_time", "_seconds"))}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if isinstance(value, float):
        return round(value, 9)
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return repr(type(value).__name__)


def _digest(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()


def _result_data(solution) -> dict:
    result = solution.result
    return {"samples": np.asarray(result.samples).tolist(), "energies": _clean(result.energies),
            "objectives": _clean(result.objectives), "feasible": np.asarray(result.feasible).tolist(),
            "info": _clean(dict(result.info)), "extras": _clean(solution.reports())}


def solves(quick: bool, only_solvers=None) -> dict[str, str]:
    import qvision
    from qvision.testing import known_answer_problems

    seeded = {"seed": 3}
    out = {}
    try:  # where the registry lives, before and after the redesign of issue 53
        from qvision.plugins_api.registry import get_problem_class
    except ImportError:
        from qvision.registry import get_problem_class
    for kind in qvision.problem_kinds():
        cls = get_problem_class(kind)
        if not cls.has_generator():
            continue
        for seed in (0, 1) if not quick else (0,):
            problem = cls.generate(seed=seed)
            for solver in only_solvers or qvision.solvers():
                declared = qvision.get_solver(solver).declared_parameters()
                params = {k: v for k, v in seeded.items() if k in declared}
                if "time_limit" in declared:
                    params["time_limit"] = 60.0
                if "emulate" in declared:  # no QPU here: the same code path on an emulated one
                    params["emulate"] = "pegasus"
                key = f"solve {kind} seed={seed} {solver}"
                out[key] = _outcome(lambda: _result_data(qvision.solve(problem, solver, **params)))
    if only_solvers:
        return out
    for case in known_answer_problems():
        for solver in ("exhaustive", "neal", "tabu", "scip", "sqa"):
            declared = qvision.get_solver(solver).declared_parameters()
            params = {k: v for k, v in seeded.items() if k in declared}
            out[f"known {case.name} {solver}"] = _outcome(
                lambda: _result_data(qvision.solve(case.problem, solver, **params)))
    from qvision.problems.kmeans import BalancedKMeans

    points = np.random.default_rng(5).normal(size=(9, 2))
    problem = BalancedKMeans(points, sizes=(3, 3, 3))
    for solver, post in [("exhaustive", ["boltzmann"]), ("neal", ["boltzmann"]), ("neal", ["lagrange"]),
                         ("neal", ["polish"]), ("neal", ["boltzmann", "maxset"]),
                         ("exhaustive", ["boltzmann", "maxset"]), ("neal", ["lagrange", "boltzmann"])]:
        params = {"seed": 4} if solver == "neal" else {}
        out[f"post {solver} {'+'.join(post)}"] = _outcome(
            lambda: _result_data(qvision.solve(problem, solver, post=post, **params)))
    return out


def _outcome(run) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return _digest(run())
        except Exception as error:  # an honest refusal is behaviour too
            return f"error {type(error).__name__}: {error}"


def commands(folder: Path, quick: bool) -> dict[str, str]:

    def cli(*args) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "qvision.cli", *map(str, args)],
                              capture_output=True, text=True, timeout=1800)

    out = {}
    for name in ("TUD-Campus", "TUD-Stadtmitte"):
        seq = folder / name
        if not seq.exists():
            cli("sample", name, "--out", seq)
        variants = {"defaults": [], "online30": ["--online", "30"], "neal": ["--solver", "neal"]}
        if quick:
            variants = {"defaults": []}
        for label, args in variants.items():
            target = folder / f"track-{name}-{label}.txt"
            done = cli("track", seq, "--out", target, "--force", "--workers", "0", *args)
            out[f"track {name} {label}"] = _file_digest(target, done, folder)
    game = folder / "game"
    cli("robots", "generate", "--out", game, "--seed", "2", "--frames", "3000", "--force")
    target = folder / "robots.json"
    out["robots solve"] = _file_digest(target, cli("robots", "solve", game, "--out", target, "--force"), folder)
    lanes = folder / "lanes"
    cli("lanes", "generate", "--out", lanes, "--trajectories", "40", "--seed", "3", "--force")
    target = folder / "lanes.json"
    out["lanes annotate"] = _file_digest(target, cli("lanes", "annotate", lanes, "--out", target, "--force"), folder)
    spec = folder / "spec.toml"  # the README tour's bench: rows without their timings
    spec.write_text('output = "bench/rows.jsonl"\n[[problems]]\nkind = "balanced-kmeans"\nseeds = [0, 1, 2]\n'
                    'grid = { points = [12], clusters = [3] }\n[[solvers]]\nname = "neal"\n'
                    'params = { num_reads = 200, seed = 1 }\n[[solvers]]\nname = "exhaustive"\n')
    rows = folder / "bench" / "rows.jsonl"
    rows.unlink(missing_ok=True)
    done = subprocess.run([sys.executable, "-m", "qvision.cli", "bench", "spec.toml", "--workers", "0"],
                          capture_output=True, text=True, timeout=1800, cwd=folder)
    kept = sorted(json.dumps(_clean({k: v for k, v in json.loads(line).items() if k not in ("version", "pid")}),
                             sort_keys=True) for line in rows.read_text().splitlines()) if rows.exists() else []
    out["bench rows"] = _digest([done.returncode, kept])
    stream = folder / "stream"
    cli("referee", "generate", "--out", stream, "--stream", "--seed", "4", "--force")
    done = cli("referee", "fuse", stream)
    out["referee fuse"] = _digest([done.returncode, done.stdout])
    return out


def _file_digest(path: Path, done: subprocess.CompletedProcess, folder: Path) -> str:
    """The output file and the printed lines, without timings and the run's own folder."""
    if done.returncode != 0:
        return f"rc {done.returncode}: {done.stderr.strip().splitlines()[-1:]}"
    text = path.read_text() if path.exists() else ""
    lines = [line.replace(str(folder), "OUT") for line in done.stdout.splitlines()
             if not re.search(r"\d s\b|ms per frame", line)]
    return _digest([text, lines])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--quick", action="store_true", help="one seed, defaults only")
    parser.add_argument("--only", choices=("solves", "commands"))
    parser.add_argument("--solvers", help="comma-separated solver names: only their generated solves")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    items = {}
    if args.only in (None, "solves"):
        items.update(solves(args.quick, args.solvers.split(",") if args.solvers else None))
    if args.only in (None, "commands"):
        items.update(commands(args.out, args.quick))
    lines = [f"{key}\t{value}" for key, value in sorted(items.items())]
    (args.out / "digest.txt").write_text("\n".join(lines) + "\n")
    print(f"{len(lines)} items written to {args.out / 'digest.txt'}")


if __name__ == "__main__":
    main()
