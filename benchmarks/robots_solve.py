"""A solve time that holds on every kind of robots game (issue 29): the default solve
(500-frame windows, then the whole game from their answer, within 60 s) against SCIP on
the whole game with the same 60 s, and the default with ``--split`` (the uncut program in
half the budget, then the cut one from its answer), on 5000-frame games of four kinds, with
the generator's pure tracklets and with tracklets made by the motion tracker (cut where a
tracklet's jersey turns team, as the default does).

Run ``python benchmarks/robots_solve.py --write-readme``. Games: held-out seeds 910-913
(never used for tuning or development), one per kind: ordinary, a team reporting the field
centre (thesis sequence 8), a weak jersey classifier (0.65), noisy self-localisation
(0.4 / 0.5 m), each with both kinds of tracklets. Weights: the shipped ones. Each finished game is appended to
``benchmarks/results/robots_solve.jsonl``, so a rerun resumes. Energies are checked
against eq. 5.1 evaluated by a loop over its definition before anything is reported.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
from _report import machine, write_section
from tqdm import tqdm

from qvision.bench import append_row, read_rows
from qvision.problems.robots import (
    GameSettings,
    TrackletAssignment,
    build_costs,
    generate_game,
    identify,
)
from qvision.problems.robots.splitting import cut_at_jersey_changes, split_costs
from qvision.problems.robots.weights import shipped_weights

HERE = Path(__file__).parent
RESULTS = HERE / "results" / "robots_solve.jsonl"
FRAMES, BUDGET = 5000, 60.0
KINDS = [("ordinary", 910, GameSettings(frames=FRAMES)),
         ("field-centre team", 911, GameSettings(frames=FRAMES, centre_team=1)),
         ("weak jersey classifier", 912, GameSettings(frames=FRAMES, jersey_accuracy=0.65)),
         ("noisy localisation", 913, GameSettings(frames=FRAMES, loc_noise=(0.4, 0.5)))]
MODES = {"default (windows, then whole)": {}, "whole game, SCIP": {"window": None, "time_limit": BUDGET},
         "default, --split": {"split": True}}
TRACKERS = ("pure", "motion")


def eq_5_1(problem: TrackletAssignment, robot: np.ndarray) -> float:
    """Eq. 5.1 by a loop over the tracklets, the pairs and the cut links (a problem of cut
    tracklets), not the model's vector code."""
    unary, pair = problem.unary_cost(), problem.pair_cost()
    total = sum(float(unary[i, j]) for j, i in enumerate(robot) if i >= 0)
    for p, (j, k) in enumerate(zip(problem.pair_j, problem.pair_k)):
        if robot[j] >= 0 and robot[j] == robot[k]:
            total += float(pair[p])
    for p, q in problem.links:
        if robot[p] >= 0 and robot[q] >= 0 and robot[p] != robot[q]:
            total += problem.cut_cost
        elif (robot[p] >= 0) != (robot[q] >= 0):
            total += problem.cut_cost / 2
    return total


def run_game(kind: str, seed: int, settings: GameSettings, mode: str, tracker: str) -> dict:
    settings = dataclasses.replace(settings, tracker=tracker)
    game = generate_game(seed, settings)
    weights, offset = shipped_weights()
    options = MODES[mode]
    solved = cut_at_jersey_changes(game).game  # the tracklets identify solves by default
    if options.get("split"):
        out = identify(game, weights=weights, offset=offset, budget=BUDGET, **options)
        problem = TrackletAssignment.from_costs(split_costs(solved)[1], weights, offset)
    else:
        costs = build_costs(solved)
        out = identify(game, weights=weights, offset=offset, costs=costs, budget=BUDGET, **options)
        problem = TrackletAssignment.from_costs(costs, weights, offset)
    direct = eq_5_1(problem, out.robot)
    assert abs(direct - out.objective) <= 1e-7 * max(1.0, abs(direct)), (direct, out.objective)
    return {"kind": kind, "seed": seed, "mode": mode, "tracker": tracker, "seconds": out.seconds,
            "status": out.status, "gap": out.gap, "mpir": out.mpir, "objective": out.objective,
            "tracklets": len(out.robot), "jersey_cuts": out.jersey_cuts, "settings": dataclasses.asdict(settings)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)
    done = {(r["kind"], r["mode"], r.get("tracker", "pure")): r
            for r in read_rows(RESULTS, required="kind")} if RESULTS.exists() else {}
    jobs = [(kind, seed, settings, mode, tracker) for tracker in TRACKERS for kind, seed, settings in KINDS
            for mode in MODES if (kind, mode, tracker) not in done]
    for kind, seed, settings, mode, tracker in tqdm(jobs, desc="games", unit="solve"):
        row = run_game(kind, seed, settings, mode, tracker)
        append_row(RESULTS, row)
        done[(kind, mode, tracker)] = row
    lines = [f"Machine: {machine()}.", "",
             "| game (5000 frames, seed) | tracklets | solve | seconds | status | certified gap | MPIR | objective |",
             "|---|---|---|---:|---|---:|---:|---:|"]
    for tracker in TRACKERS:
        for kind, seed, _ in KINDS:
            for mode in MODES:
                r = done[(kind, mode, tracker)]
                gap = "–" if r["gap"] is None else f"{100 * r['gap']:.3f} %"
                lines.append(f"| {kind} ({seed}) | {tracker} | {mode} | {r['seconds']:.1f} | {r['status']} | {gap} | "
                             f"{100 * r['mpir']:.2f} | {r['objective']:.3f} |")
    lines.append("")
    for mode in ("default (windows, then whole)", "default, --split"):
        rows = [done[(kind, mode, tracker)] for tracker in TRACKERS for kind, _, _ in KINDS]
        lines.append(f"- {mode}: slowest game {max(r['seconds'] for r in rows):.1f} s (target ≤ 60 s), largest "
                     f"certified gap {100 * max(r['gap'] or 0.0 for r in rows):.3f} %.")
    lines.append("- Every objective equals eq. 5.1 evaluated by a loop over its definition.")
    table = "\n".join(lines)
    print(table)
    if args.write_readme:
        write_section("robots-solve", table)


if __name__ == "__main__":
    main()
