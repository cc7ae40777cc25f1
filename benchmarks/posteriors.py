"""Posteriors at the defaults against the exact ones (issue 26).

Balanced k-means tasks from seeds never used to choose a setting (8000 on): 15/3/2 (15
points, 3 clusters of 5, 2 dimensions: 126,126 partitions), 16/4/4 (2,627,625 partitions;
the thesis' 20/4/4 has 488,864,376, past what enumeration does here in minutes) and IRIS
15/3 (5 flowers per species, 2-4 random features). For each sampler at its defaults
followed by ``boltzmann`` (σ = 1): the probability its posterior gives the exact MAP
solution against the exact posterior (full enumeration), the posterior's own
``missed_mass`` against the mass it really missed (``1 − p_exact / p_sampled``), how often
it calls itself reliable; and the calibration of neal's MAP probability over 60 tasks of
15/3/2 (mean MAP probability against the share of tasks whose MAP solution is the truth).
The previous default, reweighting the solve's own reads (``regime="as-solved"``), runs
beside it. Samplers without a temperature schedule (tabu, steepest descent, the emulated
QPU) can only reweight their own reads: the column "says reliable" is what matters there.

    python benchmarks/posteriors.py [--tasks 15] [--other-tasks 10] [--calibration 60] [--write-readme]

Rows go to ``benchmarks/results/posteriors.jsonl`` one task at a time; a rerun resumes.
"""

from __future__ import annotations

import argparse
import functools
import time
import warnings
from pathlib import Path

import numpy as np
from _report import machine, pyplot, save_plot, write_section
from repro_kmeans import iris_task
from tqdm import tqdm

import qvision
from qvision.bench import append_row, read_rows
from qvision.problems.kmeans import BalancedKMeans, generate_clusters

RESULTS = Path(__file__).with_name("results") / "posteriors.jsonl"
FIGURE = Path(__file__).with_name("figures") / "posteriors_calibration.png"
CONFIGS = {"neal": ("neal", {}), "sqa": ("sqa", {}), "openjij": ("openjij", {}), "tabu": ("tabu", {}),
           "steepest-descent": ("steepest-descent", {}),
           "dwave (emulated)": ("dwave", {}),
           "neal, as-solved": ("neal", {"boltzmann": {"regime": "as-solved"}})}
SOLVER_PARAMS = {"dwave": {"emulate": "pegasus"}}
SETTINGS = ("15/3/2", "16/4/4", "IRIS 15/3")
FIRST_SEED = 8000


def task(seed, setting="15/3/2"):
    if setting == "IRIS 15/3":
        points, labels, _ = iris_task(seed)
        return BalancedKMeans(points, [5, 5, 5]), labels
    per, k, dim = {"15/3/2": (5, 3, 2), "16/4/4": (4, 4, 4)}[setting]
    generated = generate_clusters((per,) * k, dim, seed=seed)
    return BalancedKMeans(generated.points, [per] * k), generated.labels


@functools.lru_cache(maxsize=4)
def exact_posterior(setting: str, seed: int):
    """The exact posterior by enumerating every balanced partition (σ = 1: T = 4σ²)."""
    problem, _ = task(seed, setting)
    return qvision.solve(problem, solver="exhaustive", num_samples=5, temperature=4.0,
                         post=["boltzmann"]).posterior


def one(config: str, seed: int, exact: bool, setting: str = "15/3/2") -> dict:
    problem, truth = task(seed, setting)
    solver, post_params = CONFIGS[config]
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solution = qvision.solve(problem, solver=solver, seed=seed, post=["boltzmann"], post_params=post_params,
                                 **SOLVER_PARAMS.get(solver, {}))
    seconds = time.perf_counter() - start  # the solve and boltzmann's draw
    posterior = solution.posterior
    truth_key = problem.canonical(problem.encode(truth)[None])[0]
    row = {"config": config, "setting": setting, "seed": seed, "map_probability": posterior.map_probability,
           "map_is_truth": bool(np.all(problem.canonical(posterior.samples[:1])[0] == truth_key)),
           "reliable": posterior.reliable, "missed_mass": posterior.info.get("missed_mass"),
           "distinct": int(len(posterior.samples)), "seconds": seconds}
    if exact:
        reference = exact_posterior(setting, seed)
        key = problem.canonical(reference.samples[:1])[0]
        hits = np.flatnonzero(np.all(problem.canonical(posterior.samples) == key, axis=1))
        p = float(posterior.probabilities[hits[0]]) if len(hits) else 0.0
        row.update(exact_map_probability=reference.map_probability, probability_of_exact_map=p)
    return row


def map_gap(row: dict) -> float:
    """How far a row's posterior puts the exact MAP solution from its exact probability."""
    return abs(row["probability_of_exact_map"] - row["exact_map_probability"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", type=int, default=15, help="tasks of 15/3/2 per sampler")
    parser.add_argument("--other-tasks", type=int, default=10, help="tasks of 16/4/4 and IRIS 15/3")
    parser.add_argument("--calibration", type=int, default=60)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args()
    # Rows of the first version of this script have no setting: all were 15/3/2.
    rows = [{"setting": "15/3/2", **r} for r in read_rows(RESULTS)] if RESULTS.exists() else []
    done = {(r["config"], r["setting"], r["seed"]) for r in rows}
    counts = {setting: args.tasks if setting == "15/3/2" else args.other_tasks for setting in SETTINGS}
    # Task by task, so each exact enumeration is done once for all samplers.
    todo = [(c, setting, FIRST_SEED + k, True) for setting in SETTINGS for k in range(counts[setting])
            for c in CONFIGS]
    todo += [("neal", "15/3/2", FIRST_SEED + k, False) for k in range(args.tasks, args.calibration)]
    for config, setting, seed, exact in tqdm([t for t in todo if t[:3] not in done], desc="posteriors"):
        row = one(config, seed, exact, setting)
        append_row(RESULTS, row)
        rows.append(row)
    lines = ["| sampler + boltzmann | setting | tasks | mean \\|p − p_exact\\| | worst | says reliable | "
             "mean missed mass: estimated / real | distinct solutions | seconds |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for config in CONFIGS:
        for setting in SETTINGS:
            mine = [r for r in rows if r["config"] == config and r["setting"] == setting
                    and "exact_map_probability" in r and r["seed"] < FIRST_SEED + counts[setting]]
            if not mine:
                continue
            gaps = [map_gap(r) for r in mine]
            real = [1 - r["exact_map_probability"] / r["probability_of_exact_map"] if r["probability_of_exact_map"]
                    else 1.0 for r in mine]
            lines.append(f"| {config} | {setting} | {len(mine)} | {np.mean(gaps):.3f} | {np.max(gaps):.3f} | "
                         f"{sum(r['reliable'] for r in mine)}/{len(mine)} | "
                         f"{np.mean([r['missed_mass'] for r in mine]):.3f} / {np.mean(real):.3f} | "
                         f"{np.mean([r['distinct'] for r in mine]):.0f} | {np.mean([r['seconds'] for r in mine]):.1f} |")
    calibration = [r for r in rows if r["config"] == "neal" and r["setting"] == "15/3/2"
                   and r["seed"] < FIRST_SEED + args.calibration]
    mean_p = float(np.mean([r["map_probability"] for r in calibration]))
    accuracy = float(np.mean([r["map_is_truth"] for r in calibration]))
    table = "\n".join(lines)
    judged = {flag: [map_gap(r) for r in rows if "exact_map_probability" in r and r["reliable"] == flag]
              for flag in (True, False)}
    trust = " ".join(f"Posteriors that call themselves {'reliable' if flag else 'unreliable'}: {len(gaps)}, "
                     f"MAP probability off by {np.mean(gaps):.3f} on average, {np.max(gaps):.3f} at worst."
                     for flag, gaps in judged.items() if gaps)
    summary = trust + " " + (f"Calibration of neal's MAP probability at the defaults over {len(calibration)} tasks: "
               f"mean {mean_p:.3f} against {accuracy:.3f} of the tasks whose MAP solution is the truth "
               f"(difference {mean_p - accuracy:+.3f}).")
    print(table, summary, sep="\n")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.5, 4))
    bins = np.linspace(0, 1, 6)
    p = np.array([r["map_probability"] for r in calibration])
    hit = np.array([r["map_is_truth"] for r in calibration], dtype=float)
    which = np.clip(np.digitize(p, bins) - 1, 0, len(bins) - 2)
    centres = [(p[which == b].mean(), hit[which == b].mean()) for b in range(len(bins) - 1) if np.any(which == b)]
    ax.plot([0, 1], [0, 1], "k:", label="calibrated")
    ax.plot(*zip(*centres), "o-", label="neal + boltzmann, defaults")
    ax.set_xlabel("MAP probability")
    ax.set_ylabel("share of tasks whose MAP is the truth")
    ax.legend()
    save_plot(fig, FIGURE)
    if args.write_readme:
        write_section("posteriors", "## Posteriors at the defaults (issue 26)\n\n`python benchmarks/posteriors.py "
                      f"--write-readme`, on {machine()}. Balanced k-means 15/3/2, 16/4/4 and IRIS 15/3, seeds "
                      f"{FIRST_SEED} on (used for nothing else); exact posteriors by enumerating every "
                      "balanced partition (126,126 and 2,627,625). Samplers without a temperature "
                      "schedule reweight their own reads (as-solved), and should say they are unreliable.\n\n"
                      f"{table}\n\n{summary}\n\n![calibration](figures/{FIGURE.name})")


if __name__ == "__main__":
    main()
