"""Reproductions of thesis chapter 7: Table 7.1, Fig. 7.2, Table 7.2, Figs. 7.3 and 7.4.

Run ``python benchmarks/repro_kmeans.py --tasks 100 --write-readme``. Each task's outcome
is appended to ``benchmarks/results/repro_kmeans.jsonl`` as it finishes, so a rerun resumes;
tables go to ``benchmarks/README.md`` and figures to ``benchmarks/figures/``.

Solvers, as in 7.4.1: SIM is simulated annealing (``neal``) with 5000 reads of 30 sweeps,
its multipliers tuned first with ``lagrange`` from a balanced k-means solution (7.3.5),
plus 20,000 reads stopping at the posterior's temperature (``boltzmann`` with
``resample=True, resample_factor=4``);
exhaustive search enumerates every balanced partition; K-means is the balanced k-means
baseline (up to 1000 iterations). Posteriors come from ``boltzmann`` with σ = 1.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np
from _report import machine, pyplot, write_section
from tqdm import tqdm

import qvision
from qvision.bench import append_row, read_rows
from qvision.problems.kmeans import BalancedKMeans, clustering_scores, generate_clusters

HERE = Path(__file__).parent
RESULTS = HERE / "results" / "repro_kmeans.jsonl"
FIGURES = HERE / "figures"
METRICS = ("accuracy", "completeness", "adjusted_rand", "fowlkes_mallows")
# The thesis' SIM: 5000 reads of 30 sweeps on dwave-samplers' schedule (chosen from the
# BQM's fields), which ends cold and finds the optimum; alone its reads collapse onto the
# MAP solution, so boltzmann adds a second run of 4 × 5000 reads stopping at the posterior's
# own temperature (β = 1 / (4σ²), σ = 1), which supplies the alternatives the posterior
# weighs (with 1 × 5000 the mean MAP probability on 15/3/2 is 0.059 above exhaustive's,
# with 4 × 0.045, measured on 60 tasks).
SIM = {"num_reads": 5000, "num_sweeps": 30}
POST = {"post": ["lagrange", "boltzmann"],
        "post_params": {"lagrange": {"start": "feasible", "base": 0.1, "max_iter": 10},
                        # the thesis' scheme: its own reads (no sampling draw of boltzmann's default)
                        "boltzmann": {"regime": "as-solved", "resample": True, "resample_factor": 4}}}
# Rows are reused only when made with these settings.
SCHEME = json.dumps([SIM, POST], sort_keys=True)
CONFIGS = [  # (points per cluster, clusters, dimensions, methods)
    (5, 3, 2, ("SIM", "K-means", "exhaustive")),
    (10, 3, 2, ("SIM", "K-means")),
    (15, 3, 2, ("SIM", "K-means")),
    (5, 2, 2, ("SIM", "K-means", "exhaustive")),
    (5, 4, 4, ("SIM", "K-means")),
]


def solve_task(points, truth, k, method, seed):
    """One method on one task: metrics, MAP probability, every solution's posterior."""
    problem = BalancedKMeans(points, [len(points) // k] * k)
    if method == "K-means":
        sol = qvision.solve(problem, solver="balanced-kmeans", seed=seed, max_iter=1000)
    elif method == "SIM":
        sol = qvision.solve(problem, solver="neal", seed=seed, **SIM, **POST)
    else:  # enumerate at the posterior's temperature (4σ²), so boltzmann reuses log A
        sol = qvision.solve(problem, solver="exhaustive", num_samples=300, temperature=4.0,
                            post=["boltzmann"])
    row = clustering_scores(sol.best.labels, truth)
    if "boltzmann" in sol.extras:
        post = sol.posterior
        # A solution is correct when it is the ground truth up to relabelling.
        truth_key = problem.canonical(problem.encode(truth)[None])[0]
        correct = np.all(problem.canonical(post.samples) == truth_key, axis=1).tolist()
        row.update(map_probability=post.map_probability,
                   solutions=[[float(p), c] for p, c in zip(post.probabilities, correct)])
    return row


def make_task(setting, seed):
    """Points, truth and cluster count of a task: ``("iris",)`` or ``(per, k, dim)``."""
    if setting[0] == "iris":
        return iris_task(seed)
    per, k, dim = setting
    task = generate_clusters((per,) * k, dim, seed=seed)
    return task.points, task.labels, k


def _job(item):
    name, setting, method, seed = item
    points, truth, k = make_task(setting, seed)
    return {"config": name, "method": method, "seed": seed, "scheme": SCHEME,
            **solve_task(points, truth, k, method, seed)}


def run_config(name, setting, methods, tasks, rows, workers, progress=True):
    """Solve the missing (task, method) pairs in parallel; append each row as it finishes."""
    from qvision.executors import executor

    done = {(r["config"], r["method"], r["seed"]) for r in rows}
    todo = [(name, setting, m, seed) for seed in range(tasks) for m in methods
            if (name, m, seed) not in done]
    with executor(workers) as pool, tqdm(total=len(todo), desc=name, disable=not progress) as bar:
        for _, row in pool.map_unordered(_job, todo):
            if isinstance(row, BaseException):
                raise row
            append_row(RESULTS, row)
            rows.append(row)
            bar.update(1)


def iris_task(seed):
    from sklearn.datasets import load_iris

    iris = load_iris()
    rng = np.random.default_rng(seed)
    rows = np.concatenate([rng.choice(np.flatnonzero(iris.target == c), 5, replace=False)
                           for c in range(3)])
    features = np.sort(rng.choice(4, size=rng.integers(2, 5), replace=False))
    return iris.data[np.ix_(rows, features)], iris.target[rows], 3


def table(rows, configs, tasks):
    lines = ["| points / clusters / dims | method | tasks | accuracy | completeness | ARI | FMI |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for name, methods in configs:
        for method in methods:
            sel = [r for r in rows if r["config"] == name and r["method"] == method and r["seed"] < tasks]
            if not sel:
                continue
            cells = []
            for metric in METRICS:
                values = 100 * np.array([r[metric] for r in sel])
                cells.append(f"{values.mean():.1f} ± {values.std(ddof=1) / np.sqrt(len(values)):.1f}")
            lines.append(f"| {name} | {method} | {len(sel)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def calibration(rows, name, tasks, path):
    """Reliability diagram of every returned solution's posterior (Fig. 7.2)."""
    plt = pyplot()

    bins = np.linspace(0, 1, 11)
    summary = {}
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot([0, 1], [0, 1], "k--", lw=1)
    for method in ("exhaustive", "SIM"):
        sel = [r for r in rows if r["config"] == name and r["method"] == method and r["seed"] < tasks]
        if not sel:
            continue
        pairs = np.array([s for r in sel for s in r["solutions"]], dtype=float)
        which = np.clip(np.digitize(pairs[:, 0], bins) - 1, 0, 9)
        mean_p = np.array([pairs[which == b, 0].mean() if np.any(which == b) else np.nan for b in range(10)])
        freq = np.array([pairs[which == b, 1].mean() if np.any(which == b) else np.nan for b in range(10)])
        count = np.bincount(which, minlength=10)
        ece = float(np.nansum(count * np.abs(mean_p - freq)) / count.sum())
        maps = np.array([r["map_probability"] for r in sel])
        acc = np.array([r["accuracy"] for r in sel])
        map_bin = np.clip(np.digitize(maps, bins) - 1, 0, 9)
        map_ece = float(sum(np.abs(maps[map_bin == b].mean() - acc[map_bin == b].mean()) * np.sum(map_bin == b)
                            for b in range(10) if np.any(map_bin == b)) / len(maps))
        summary[method] = {"ece": ece, "map_ece": map_ece, "mean_map_probability": float(maps.mean()),
                           "map_accuracy": float(acc.mean()), "tasks": len(sel),
                           "solutions": int(len(pairs))}
        ax.plot(mean_p, freq, "o-", label=f"{method} (ECE {ece:.4f})")
    ax.set(xlabel="predicted posterior", ylabel="fraction correct", title=f"calibration, {name}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return summary


def sparsification(rows, name, tasks, path):
    """ARI of the remaining tasks as the least probable are removed (Fig. 7.3)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6, 4))
    for method in ("exhaustive", "SIM"):
        sel = [r for r in rows if r["config"] == name and r["method"] == method and r["seed"] < tasks]
        if not sel:
            continue
        ari = np.array([r["adjusted_rand"] for r in sel])
        for order, style, label in ((np.argsort([r["map_probability"] for r in sel]), "-", method),
                                    (np.argsort(ari), "--", f"{method} oracle")):
            kept = [ari[order[i:]].mean() for i in range(len(order) - 1)]
            ax.plot(np.arange(len(kept)) / len(order), kept, style, label=label)
    ax.set(xlabel="fraction of tasks removed", ylabel="mean adjusted Rand index",
           title=f"sparsification, {name}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def maxset_figure(path, seed=3):
    """Maxsets of one 15-point task, one panel per step of Algorithm 1 (Fig. 7.4)."""
    plt = pyplot()

    task = generate_clusters((5, 5, 5), seed=seed)
    problem = task.problem()
    sol = qvision.solve(problem, solver="exhaustive", num_samples=300, post=["boltzmann"])
    post = sol.posterior
    current = problem.item_answer(post.samples[0])
    steps, p = [(current.copy(), post.probabilities[0])], post.probabilities[0]
    for i in range(1, min(4, len(post.samples))):
        current = problem.intersect_answers(current, post.samples[i])
        p += post.probabilities[i]
        steps.append((current.copy(), p))
    fig, axes = plt.subplots(1, len(steps), figsize=(3.2 * len(steps), 3.2))
    markers = "os^"
    for ax, (labels, prob) in zip(np.atleast_1d(axes), steps):
        for c in range(3):
            for g in range(3):
                sel = (task.labels == g) & (labels == c)
                ax.scatter(*task.points[sel].T, marker=markers[g], color=f"C{c}")
            removed = (task.labels == c) & (labels < 0)
            ax.scatter(*task.points[removed].T, marker=markers[c], color="0.75")
        ax.set_title(f"p = {prob:.2f}, {int((labels >= 0).sum())} points")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int, default=100, help="tasks per setting (thesis: 1000)")
    parser.add_argument("--calibration-tasks", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    FIGURES.mkdir(exist_ok=True)
    rows = [r for r in read_rows(RESULTS) if r.get("scheme") == SCHEME]
    configs = []
    for per, k, dim, methods in CONFIGS:
        name = f"{per * k}/{k}/{dim}"
        tasks = args.calibration_tasks if name == "15/3/2" else args.tasks
        run_config(name, (per, k, dim), methods, tasks, rows, args.workers)
        configs.append((name, methods))
    run_config("IRIS 15/3", ("iris",), ("SIM", "K-means", "exhaustive"), args.tasks, rows,
               args.workers)

    synthetic_table = table(rows, configs, max(args.tasks, args.calibration_tasks))
    iris_table = table(rows, [("IRIS 15/3", ("SIM", "K-means", "exhaustive"))], args.tasks)
    summary = calibration(rows, "15/3/2", args.calibration_tasks, FIGURES / "calibration_15_3_2.png")
    sparsification(rows, "15/3/2", args.calibration_tasks, FIGURES / "sparsification_15_3_2.png")
    maxset_figure(FIGURES / "maxsets_15_3_2.png")
    lines = [f"Machine: {machine()}.", "", "Table 7.1 (synthetic; mean ± standard error, %):", "",
             synthetic_table, "", "Table 7.2 (IRIS subsets: 5 flowers per species, 2–4 random "
             "features):", "", iris_table, "", "Calibration on 15/3/2 (Fig. 7.2, "
             "`figures/calibration_15_3_2.png`; every returned solution binned by posterior):", ""]
    lines.append("| method | tasks | solutions binned | mean MAP probability | MAP accuracy | "
                 "ECE, all solutions | ECE, MAP solutions |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|")
    for method, s in summary.items():
        lines.append(f"| {method} | {s['tasks']} | {s['solutions']:,} | {s['mean_map_probability']:.3f} | "
                     f"{s['map_accuracy']:.3f} | {s['ece']:.4f} | {s['map_ece']:.3f} |")
    lines += ["", "Figures: `figures/sparsification_15_3_2.png` (Fig. 7.3), "
              "`figures/maxsets_15_3_2.png` (Fig. 7.4)."]
    text = "\n".join(lines)
    print(text)
    (HERE / "results" / "repro_kmeans_summary.json").write_text(json.dumps(summary, indent=1))
    if args.write_readme:
        write_section("repro-kmeans", text)


if __name__ == "__main__":
    main()
