"""``qvision demo``: balanced k-means on a 15-point IRIS subset, exact and annealed."""

from __future__ import annotations

import time

import numpy as np

__all__ = ["iris_subset", "run_demo"]


def iris_subset(per_class: int = 5, seed: int = 0):
    """``per_class`` random IRIS flowers of each species (all four features) and the species."""
    from sklearn.datasets import load_iris

    iris = load_iris()
    rng = np.random.default_rng(seed)
    rows = np.concatenate([rng.choice(np.flatnonzero(iris.target == c), per_class, replace=False)
                           for c in range(3)])
    rows = rng.permutation(rows)
    return iris.data[rows], iris.target[rows]


def run_demo(seed: int = 0, num_reads: int = 500, echo=print) -> dict[str, dict]:
    """Cluster the IRIS subset with ``exhaustive`` and ``neal``; print and return the rows."""
    from qvision import solve

    from .metrics import clustering_scores
    from .model import BalancedKMeans

    points, species = iris_subset(seed=seed)
    problem = BalancedKMeans(points, sizes=(5, 5, 5))
    echo(f"IRIS subset: {len(points)} flowers, 4 features, 3 species of 5 (seed {seed})")
    echo(f"species     : {' '.join(map(str, species))}")
    runs = {
        "exhaustive": {},
        "neal": {"num_reads": num_reads, "seed": seed},
    }
    rows = {}
    for name, params in runs.items():
        start = time.perf_counter()
        solution = solve(problem, solver=name, **params)
        elapsed = time.perf_counter() - start
        labels = solution.best.labels
        scores = clustering_scores(labels, species)
        rows[name] = {"labels": labels, "objective": solution.objective, "time": elapsed,
                      **scores}
        echo(f"{name:<12}: {' '.join(map(str, labels))}")
        echo(f"{'':<12}  objective {solution.objective:.4f}   time {elapsed:.3f} s   "
             f"agreement with species {scores['point_agreement']:.0%}   "
             f"adjusted Rand {scores['adjusted_rand']:.3f}")
    info = solve(problem, solver="exhaustive", num_samples=1).info
    echo(f"exhaustive visited {info['num_states_visited']:,} balanced partitions; "
         f"log partition function at T=1: {info['log_partition']:.4f}")
    same = np.isclose(rows["neal"]["objective"], rows["exhaustive"]["objective"])
    echo("neal " + ("found the exact optimum" if same else "did not reach the exact optimum"))
    return rows
