"""Lane assignment and action labelling (thesis ch. 2) on generated urban traffic: accuracy
against the generator's truth, every solver against Viterbi, and Viterbi's throughput.

Run: ``python benchmarks/lanes.py --write-readme``. Rows go to
``benchmarks/results/lanes.jsonl`` one at a time; a rerun skips those already there
(``--fresh`` starts over). The figure is ``benchmarks/figures/lanes_actions.png``.

Seeds: trajectories for the tables come from generator seeds 7000–7002, which nothing
was developed or tuned on (development used 1, 3, 5, 9, 77; the tests use others).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from _report import machine, write_section

import qvision
from qvision.bench import append_row, read_rows
from qvision.problems.lanes.actions import extract_actions
from qvision.problems.lanes.annotate import action_metrics, annotate_one
from qvision.problems.lanes.decoding import viterbi
from qvision.problems.lanes.generator import ACTIONS, drive_many, urban_map
from qvision.problems.lanes.model import LaneAssignment
from qvision.problems.lanes.plot import plot_annotations

RESULTS = Path(__file__).with_name("results") / "lanes.jsonl"
FIGURE = Path(__file__).with_name("figures") / "lanes_actions.png"
ACCURACY_SEED, SOLVER_SEED, SPEED_SEED = 7000, 7001, 7002
SOLVERS = {"viterbi": {}, "scip": {}, "neal": {"seed": 0}, "tabu": {"seed": 0}}
SHORT = 8  # samples in the windows exhaustive enumeration solves


def accuracy_row(world, count: int) -> dict:
    trajectories = drive_many(world, count, seed=ACCURACY_SEED, steps=50)
    rows = [{"id": str(k), "positions": t.positions} for k, t in enumerate(trajectories)]
    start = time.perf_counter()
    annotated = [annotate_one(world.lane_map, row, top=0, paths=10) for row in rows]
    seconds = time.perf_counter() - start
    metrics = action_metrics([t.actions for t in trajectories], annotated)
    return {"part": "accuracy", "solver": "viterbi", "seed": ACCURACY_SEED, "seconds": seconds, **metrics}


def solver_rows(world, count: int, done: set):
    trajectories = drive_many(world, count, seed=SOLVER_SEED, steps=50)
    problems = [LaneAssignment(world.lane_map, t.positions) for t in trajectories]
    reference = [viterbi(p) for p in problems]
    for name, params in [("exhaustive", {}), *SOLVERS.items()]:
        if name in done:
            continue
        agree, gaps, seconds = 0, [], 0.0
        for problem, (choice, cost) in zip(problems, reference):
            if name == "exhaustive":  # its 8-sample window, against Viterbi on the same window
                problem = LaneAssignment(world.lane_map, problem.positions[:SHORT])
                choice, cost = viterbi(problem)
            start = time.perf_counter()
            solution = qvision.solve(problem, solver=name, **params)
            seconds += time.perf_counter() - start
            sample = solution.best_sample
            if sample is not None:
                agree += bool(np.array_equal(problem.choices(sample)[0], choice))
                gaps.append(float(solution.objective - cost))
        yield {"part": "solvers", "solver": name, "seed": SOLVER_SEED, "trajectories": len(problems),
               "samples": SHORT if name == "exhaustive" else 50, "agree_with_viterbi": agree / len(problems),
               "feasible": len(gaps) / len(problems), "mean_gap": float(np.mean(gaps)) if gaps else None,
               "ms_per_trajectory": 1000 * seconds / len(problems)}


def speed_row(world, count: int) -> dict:
    trajectories = drive_many(world, count, seed=SPEED_SEED, steps=50)
    start = time.perf_counter()
    for t in trajectories:
        viterbi(LaneAssignment(world.lane_map, t.positions))
    decode = time.perf_counter() - start
    start = time.perf_counter()
    for t in trajectories:
        problem = LaneAssignment(world.lane_map, t.positions)
        extract_actions(problem, viterbi(problem)[0])
    annotate = time.perf_counter() - start
    return {"part": "speed", "solver": "viterbi", "seed": SPEED_SEED, "trajectories": count,
            "decoded_per_minute": 60 * count / decode, "annotated_per_minute": 60 * count / annotate}


def figure(world) -> None:
    chosen = [t for t in drive_many(world, 200, seed=ACCURACY_SEED, steps=120)
              if len(t.maneuvers) >= 2][:4]
    shown = []
    for t in chosen:
        problem = LaneAssignment(world.lane_map, t.positions)
        shown.append((t.positions, extract_actions(problem, viterbi(problem)[0]).actions))
    plot_annotations(world.lane_map, shown, FIGURE, title="decoded actions, 12 s trajectories (seed 7000)")


def table(rows: dict) -> list[str]:
    acc, speed = rows.get(("accuracy", "viterbi")), rows.get(("speed", "viterbi"))
    lines = [f"Machine: {machine()}.", "",
             "Map: `urban_map()` — 3 × 3 signalised intersections 100 m apart, 2 lanes per direction, "
             "segments of 25 m (200 segments). Trajectories: 50 samples at 10 Hz, 0.3 m position noise. "
             "HMM: σ = 1 m, gate 5 m, α = 0.001, weights 1.0 / 1.0 / 0.5 / 0.3 (stay, successor, "
             "predecessor, neighbour)."]
    if acc:
        ap = acc.get("average_precision", {})
        lines += ["", f"**Against the generator's truth** ({acc['trajectories']} trajectories, seed "
                  f"{acc['seed']}): per-step accuracy **{100 * acc['step_accuracy']:.1f} %**, valid paths "
                  f"{100 * acc['valid_share']:.1f} %.", "", "| action | AP |", "|---|---:|"]
        lines += [f"| {name} | {ap[name]:.3f} |" for name in ACTIONS if ap.get(name) is not None]
    solvers = [r for (part, _), r in rows.items() if part == "solvers"]
    if solvers:
        lines += ["", f"**Solvers against Viterbi** (the same {solvers[0]['trajectories']} trajectories, "
                  f"seed {SOLVER_SEED}; exhaustive on their first {SHORT} samples):", "",
                  "| solver | samples | same path as Viterbi | mean objective gap | ms / trajectory |",
                  "|---|---:|---:|---:|---:|"]
        for r in solvers:
            gap = "—" if r["mean_gap"] is None else f"{r['mean_gap']:.2e}"
            lines.append(f"| {r['solver']} | {r['samples']} | {100 * r['agree_with_viterbi']:.0f} % | {gap} "
                         f"| {r['ms_per_trajectory']:.1f} |")
    if speed:
        scip = rows.get(("solvers", "scip"))
        scip_per_minute = 60000 / scip["ms_per_trajectory"] if scip else None
        ratio = f" ({speed['decoded_per_minute'] / scip_per_minute:.0f}× SCIP's rate in this run)" if scip else ""
        lines += ["", f"**Throughput** ({speed['trajectories']} trajectories of 50 samples, seed {SPEED_SEED}, "
                  f"one core): Viterbi decodes **{speed['decoded_per_minute']:,.0f} per minute**{ratio}; "
                  f"with the actions read off, {speed['annotated_per_minute']:,.0f} per minute."]
    lines += ["", f"![decoded actions](figures/{FIGURE.name})"]
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-readme", action="store_true")
    parser.add_argument("--fresh", action="store_true", help="ignore earlier results")
    parser.add_argument("--trajectories", type=int, default=500, help="for the accuracy table")
    parser.add_argument("--solver-trajectories", type=int, default=50)
    parser.add_argument("--speed-trajectories", type=int, default=10000)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    RESULTS.parent.mkdir(exist_ok=True)
    if args.fresh and RESULTS.exists():
        RESULTS.unlink()
    rows = {(r["part"], r["solver"]): r for r in read_rows(RESULTS, required="solver")
            if isinstance(r, dict) and {"part", "solver"} <= set(r)} if RESULTS.exists() else {}
    world = urban_map()

    def record(row):
        rows[(row["part"], row["solver"])] = row
        append_row(RESULTS, row)
        print({k: v for k, v in row.items() if k != "average_precision"}, flush=True)

    if ("accuracy", "viterbi") not in rows:
        record(accuracy_row(world, args.trajectories))
    for row in solver_rows(world, args.solver_trajectories, {s for p, s in rows if p == "solvers"}):
        record(row)
    if ("speed", "viterbi") not in rows:
        record(speed_row(world, args.speed_trajectories))
    figure(world)
    text = "\n".join(table(rows))
    print(text)
    if args.write_readme:
        write_section("lanes", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
