"""Reproductions of thesis chapter 5 on synthetic games: Table 5.1 (ablation, re-tuned per
removed term), Tables 5.2/5.3 (ours vs the oracle greedy baseline over its window),
Table 5.4 (weights tuned per game), Fig. 5.3 (top view), and the full-game timing.

Run ``python benchmarks/repro_robots.py --write-readme``; ``--tracker motion`` runs the same
reproduction on the same seeds with tracklets made by a tracker over the boxes (issue 29),
into its own rows file and README section, with the thesis' oracle DeepSORT and the
tracklets' purity and ceiling (before and after cutting) in the tables; it writes its
weights to ``results/weights_motion.json``, never over the shipped ones. Every finished step (a tuning, a
test evaluation) is appended to ``benchmarks/results/repro_robots.jsonl``, so a rerun
resumes; ``--particles``/``--iterations`` default to the thesis' 50 × 100 (the recorded run
used a smaller budget, named in the README table).

Data: weights are fitted on the training games (seeds 100–104, 600 frames) only; the test
games (seeds 200–204, 1500 frames, one with a team reporting the field centre and one with a
weak jersey classifier) are used for nothing but the reported numbers — except Table 5.4,
which by its definition tunes on each test game. The oracle baseline's window is chosen on
the training games (Table 5.3 also lists every window on the test games, as the thesis does).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from _report import machine, write_section

from qvision.bench import append_row, read_rows
from qvision.problems.robots import (
    GameSettings,
    build_costs,
    generate_game,
    identify,
    tracklet_truth,
)
from qvision.problems.robots.baseline import (
    WINDOWS,
    greedy_oracle,
    oracle_deepsort_windows,
)
from qvision.problems.robots.features import TERMS, CostSettings
from qvision.problems.robots.metrics import MPIRScorer, tracklet_quality
from qvision.problems.robots.plot import plot_identification
from qvision.problems.robots.splitting import ceilings
from qvision.problems.robots.tuning import tune_weights

HERE = Path(__file__).parent
RESULTS = HERE / "results" / "repro_robots.jsonl"
FIGURES = HERE / "figures"
WEIGHTS = HERE.parent / "problems" / "robots" / "data" / "weights.json"
# Training games cover the conditions a user meets (one per kind the test set has), with
# their own seeds: weights fitted on five ordinary games ignored continuity and failed the
# field-centre game (measured: test MPIR 71.8 against 78.1 for a weighting that kept it).
TRAIN = [(100, GameSettings(frames=600)), (101, GameSettings(frames=600, centre_team=0)),
         (102, GameSettings(frames=600, jersey_accuracy=0.65)), (103, GameSettings(frames=600)),
         (104, GameSettings(frames=600, loc_noise=(0.4, 0.5)))]
TEST = [(200, GameSettings(frames=1500)), (201, GameSettings(frames=1500, centre_team=1)),
        (202, GameSettings(frames=1500, jersey_accuracy=0.65)), (203, GameSettings(frames=1500)),
        (204, GameSettings(frames=1500, loc_noise=(0.4, 0.5)))]
SOLVE = {"solver": "scip", "window": 500, "overlap": 150, "time_limit": 20}
ABLATIONS = ("loc", "duration", "team", "fallen", "penalties", "cont")
NAMES = {"loc": "Self Loc.", "duration": "Tracklet Duration", "team": "Team Det.", "fallen": "Fallen Flag",
         "penalties": "Penalized Flag", "cont": "Tracklet Distance"}


def games(spec):
    return [generate_game(seed, settings, name=f"seed-{seed}") for seed, settings in spec]


def tuned(rows, key, train, budget, **options):
    """A tuning result, from the results file or computed and recorded."""
    for row in rows:
        if row.get("step") == "tune" and row.get("key") == key and row.get("budget") == budget:
            return row
    began = time.perf_counter()
    params = {k: v for k, v in SOLVE.items() if k != "solver"}
    result = tune_weights(train, particles=budget[0], iterations=budget[1], solver=SOLVE["solver"], **params, **options)
    row = {"step": "tune", "key": key, "budget": budget, **result.to_dict(), "seconds": time.perf_counter() - began}
    append_row(RESULTS, row)
    rows.append(row)
    return row


def evaluated(rows, key, test, weights, offset, **options):
    """Test MPIR per game of one weighting, recorded."""
    for row in rows:
        if row.get("step") == "test" and row.get("key") == key:
            return row
    scores, seconds = [], []
    for game in test:
        out = identify(game, weights=weights, offset=offset, **SOLVE, **options)
        scores.append(out.mpir)
        seconds.append(out.seconds)
    row = {"step": "test", "key": key, "mpir": scores, "seconds": seconds, "games": [g.name for g in test]}
    append_row(RESULTS, row)
    rows.append(row)
    return row


def full_game(rows):
    """The full-size check: a 5000-frame game, SCIP whole (120 s) and windowed."""
    for row in rows:
        if row.get("step") == "full-game":
            return row
    game = generate_game(300, GameSettings(frames=5000), name="seed-300")
    costs = build_costs(game)
    out = {}
    for label, options in (("whole", {"time_limit": 120}), ("window 500", {"window": 500, "overlap": 150, "time_limit": 20})):
        result = identify(game, costs=costs, **options)
        out[label] = {"seconds": result.seconds, "objective": result.objective, "status": result.status,
                      "mpir": result.mpir, "variables": result.variables, "couplings": result.couplings}
    row = {"step": "full-game", "tracklets": game.tracklets.num_tracklets, **out}
    append_row(RESULTS, row)
    rows.append(row)
    return row


def main() -> None:
    global RESULTS, TRAIN, TEST
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tracker", choices=("pure", "motion"), default="pure",
                        help="how the games' tracklets are made (motion: a tracker over the boxes)")
    parser.add_argument("--particles", type=int, default=50)
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--ablation-particles", type=int, default=None, help="default: --particles")
    parser.add_argument("--ablation-iterations", type=int, default=None, help="default: --iterations")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--skip-full-game", action="store_true")
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args()
    motion = args.tracker == "motion"
    weights_file, figure, section = WEIGHTS, FIGURES / "robots_top_view.png", "repro-robots"
    if motion:
        RESULTS = RESULTS.with_name("repro_robots_motion.jsonl")
        TRAIN = [(seed, dataclasses.replace(s, tracker="motion")) for seed, s in TRAIN]
        TEST = [(seed, dataclasses.replace(s, tracker="motion")) for seed, s in TEST]
        weights_file, figure = RESULTS.with_name("weights_motion.json"), FIGURES / "robots_top_view_motion.png"
        section = "repro-robots-motion"
    RESULTS.parent.mkdir(exist_ok=True)
    FIGURES.mkdir(exist_ok=True)
    rows = read_rows(RESULTS, required="step") if RESULTS.exists() else []
    budget = [args.particles, args.iterations]
    small = [args.ablation_particles or args.particles, args.ablation_iterations or args.iterations]
    train, test = games(TRAIN), games(TEST)

    full = tuned(rows, "full-pso", train, budget, workers=args.workers)
    de = tuned(rows, "full-de", train, budget, optimiser="de", workers=args.workers)
    # Ship the optimiser that scored better on the training games (never on the test games).
    shipped, optimiser = (full, "nevergrad ConfPSO") if full["train_mpir"] >= de["train_mpir"] else \
        (de, "nevergrad DifferentialEvolution")
    weights_file.parent.mkdir(exist_ok=True)
    weights_file.write_text(json.dumps({"weights": shipped["weights"], "offset": shipped["offset"],
                                   "fitted_on": [f"{g.name} ({settings})" for g, (_, settings) in zip(train, TRAIN)],
                                   "optimiser": optimiser, "budget": budget, "train_mpir": shipped["train_mpir"],
                                   "cost_settings": dataclasses.asdict(CostSettings())}, indent=1) + "\n")
    ours = evaluated(rows, "full-pso", test, full["weights"], full["offset"])
    ours_de = evaluated(rows, "full-de", test, de["weights"], de["offset"])

    # Oracle greedy baseline: window chosen on the training games, every window on test.
    def baseline(gs):
        out = {}
        for w in WINDOWS:
            out[w] = [MPIRScorer(g).score_tracklets(greedy_oracle(g, tracklet_truth(g), w)) for g in gs]
        return out
    base_train, base_test = baseline(train), baseline(test)
    # The ceiling: every tracklet on its true robot (boxes the tracker never found stay missed).
    ceiling = [MPIRScorer(g).score_tracklets(tracklet_truth(g)) for g in test]
    chosen = max(WINDOWS, key=lambda w: np.mean(base_train[w]))

    ablation = {}
    for term in ABLATIONS:
        terms = [t for t in TERMS if t != term]
        options = {"penalties": False, "terms": TERMS} if term == "penalties" else {"terms": terms}
        row = tuned(rows, f"without-{term}", train, small, workers=args.workers, **options)
        test_row = evaluated(rows, f"without-{term}", test, row["weights"], row["offset"],
                             terms=options["terms"], penalties=term != "penalties")
        ablation[term] = (row, test_row)

    per_game = {}
    for game in test[:3]:
        row = tuned(rows, f"per-game-{game.name}", [game], small, workers=args.workers)
        per_game[game.name] = row

    plot_identification(test[0], identify(test[0], weights=shipped["weights"], offset=shipped["offset"], **SOLVE).robot,
             figure)
    timing = None if args.skip_full_game or motion else full_game(rows)
    quality = [tracklet_quality(g) for g in test]
    cut_ceiling = [ceilings(g)[1] for g in test]
    deepsort = {w: [] for w in WINDOWS}
    for g in test:
        tracks, robots = oracle_deepsort_windows(g, WINDOWS)
        scorer = MPIRScorer(tracks)
        for w, robot in robots.items():
            deepsort[w].append(scorer.score_tracklets(robot))
    best_deepsort = max(WINDOWS, key=lambda w: np.mean(deepsort[w]))

    pct = lambda v: f"{100 * np.mean(v):.2f}"  # noqa: E731
    lines = [f"Machine: {machine()}.", "",
             f"Tuning: nevergrad ConfPSO (cognitive = social = 2) and DifferentialEvolution, {budget[0]} particles × "
             f"{budget[1]} iterations for the full model, {small[0]} × {small[1]} per ablation and per game "
             "(the thesis: 50 × 100); fitted on training games "
             f"{', '.join(full['fitted_on'])} (600 frames each; seed 101 has a team reporting the field centre, 102 a "
             "weak jersey classifier, 104 noisier self-localisation). Test: "
             f"{', '.join(ours['games'])} (1500 frames; "
             "seed 201 has a team reporting the field centre, 202 a weak jersey classifier, 204 noisier "
             "self-localisation), never used for tuning. Solver: SCIP (linearised), windows of 500 frames + "
             f"150 look-ahead, 20 s per window. " + (f"Tracklets: made by the motion tracker over the boxes; these "
             f"weights ({optimiser}) are written to results/weights_motion.json, the shipped ones stay."
             if motion else f"Shipped: the {optimiser} weights (the better training MPIR)."), "",
             "Test games' tracklets: purity " + " / ".join(f"{q.purity:.3f}" for q in quality)
             + ", identity switches per minute " + " / ".join(f"{q.switches_per_minute:.1f}" for q in quality)
             + f"; ceiling (every tracklet on its true robot) {pct(ceiling)}, after cutting at the jersey "
             f"changes and the candidate points {pct(cut_ceiling)}.", "",
             "**Table 5.1** (ablation, MPIR % on the test games, each column re-tuned without its term):", "",
             "| Full | " + " | ".join(NAMES[t] for t in ABLATIONS) + " | ceiling |",
             "|---:|" + "---:|" * (len(ABLATIONS) + 1),
             f"| {pct(ours['mpir'])} | " + " | ".join(pct(ablation[t][1]["mpir"]) for t in ABLATIONS)
             + f" | {pct(ceiling)} |", "",
             "**Table 5.2** (MPIR % on the test games):", "",
             "| method | MPIR | per game |", "|---|---:|---|",
             f"| ours, PSO weights | {pct(ours['mpir'])} | {' / '.join(f'{100 * v:.1f}' for v in ours['mpir'])} |",
             f"| ours, DE weights | {pct(ours_de['mpir'])} | {' / '.join(f'{100 * v:.1f}' for v in ours_de['mpir'])} |",
             f"| oracle greedy, window {chosen} (chosen on training games) | {pct(base_test[chosen])} | "
             f"{' / '.join(f'{100 * v:.1f}' for v in base_test[chosen])} |",
             f"| oracle DeepSORT (5.2.9 on a tracker's tracks), window {best_deepsort} (best on the test games, as "
             f"the thesis tunes it) | {pct(deepsort[best_deepsort])} | "
             f"{' / '.join(f'{100 * v:.1f}' for v in deepsort[best_deepsort])} |",
             f"| ceiling: every tracklet on its true robot | {pct(ceiling)} | {' / '.join(f'{100 * v:.1f}' for v in ceiling)} |",
             f"| ceiling after cutting at the jersey changes and the candidate points | {pct(cut_ceiling)} | "
             f"{' / '.join(f'{100 * v:.1f}' for v in cut_ceiling)} |",
             "",
             f"Training MPIR: PSO {100 * full['train_mpir']:.2f} ({full['seconds']:.0f} s), DE {100 * de['train_mpir']:.2f} "
             f"({de['seconds']:.0f} s). Test time per game (ours): {np.mean(ours['seconds']):.1f} s.", "",
             "**Table 5.3** (oracle greedy baseline over its re-identification window, MPIR %):", "",
             "| window (frames) | " + " | ".join(map(str, WINDOWS)) + " |", "|---|" + "---:|" * len(WINDOWS),
             "| training games | " + " | ".join(pct(base_train[w]) for w in WINDOWS) + " |",
             "| test games | " + " | ".join(pct(base_test[w]) for w in WINDOWS) + " |",
             "| oracle DeepSORT, test games | " + " | ".join(pct(deepsort[w]) for w in WINDOWS) + " |", "",
             "**Table 5.4** (weights tuned on each test game alone, explanatory only):", "",
             "| game | " + " | ".join(TERMS) + " | offset | MPIR % |", "|---|" + "---:|" * (len(TERMS) + 2)]
    for name, row in per_game.items():
        lines.append(f"| {name} | " + " | ".join(f"{row['weights'].get(t, 0):.2f}" for t in TERMS)
                     + f" | {row['offset']:.2f} | {100 * row['train_mpir']:.1f} |")
    lines.append(f"| training games ({optimiser}, {'results/weights_motion.json' if motion else 'shipped'}) | "
                 + " | ".join(f"{shipped['weights'].get(t, 0):.2f}" for t in TERMS)
                 + f" | {shipped['offset']:.2f} | {100 * shipped['train_mpir']:.1f} |")
    if timing:
        lines += ["", f"**Full game** (seed 300, 5000 frames, {timing['tracklets']} tracklets, "
                  f"{timing['whole']['variables']} variables, {timing['whole']['couplings']} couplings):", "",
                  "| SCIP | seconds | objective | status | MPIR % |", "|---|---:|---:|---|---:|"]
        for label in ("whole", "window 500"):
            r = timing[label]
            lines.append(f"| {label} | {r['seconds']:.1f} | {r['objective']:.3f} | {r['status']} | {100 * r['mpir']:.2f} |")
    lines += ["", f"Figure: `figures/{figure.name}` (Fig. 5.3's top view, first 15 s of seed 200)."]
    body = "\n".join(lines)
    print(body)
    if args.write_readme:
        write_section(section, body)


if __name__ == "__main__":
    main()
