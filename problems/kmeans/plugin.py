"""The balanced k-means family's plugin: its problem, its baseline solver, ``qvision demo``
and its known-answer cases for the conformance kit."""

from __future__ import annotations

import itertools

import numpy as np

from qvision.cli import int_at_least
from qvision.plugins_api.hookspecs import hookimpl

from .solver import BalancedKMeansSolver


@hookimpl
def register_problems(register):
    from .model import BalancedKMeans  # here, not above: `qvision --help` stays light

    register(BalancedKMeans)


@hookimpl
def register_solvers(register):
    register(BalancedKMeansSolver)


def _demo(args) -> int:
    from .demo import run_demo

    run_demo(seed=args.seed, num_reads=args.num_reads)
    return 0


@hookimpl
def register_commands(cli):
    demo = cli.add_command("demo", _demo,
                           help="cluster a 15-point IRIS subset with exhaustive and neal")
    demo.add_argument("--seed", type=int_at_least(0), default=0, help="subset and sampler seed")
    demo.add_argument("--num-reads", type=int_at_least(1), default=500, help="neal's reads")


def _case(points_per_cluster, seed: int):
    from qvision.testing import KnownAnswer

    from .synthetic import generate_clusters

    problem = generate_clusters(points_per_cluster, dim=2, seed=seed).problem()
    k, n = problem.num_clusters, problem.num_points
    best = np.inf
    # Every labelling with the right sizes, scored by the cluster-mean form of eq. 7.14.
    for labels in itertools.product(range(k), repeat=n):
        if tuple(np.bincount(labels, minlength=k)) == problem.sizes:
            best = min(best, problem.objective_of(np.array(labels)))
    return KnownAnswer(f"balanced-kmeans-{n}x{k}", problem, best)


@hookimpl
def register_known_answers(register):
    register(_case((3, 3), seed=3))
    register(_case((2, 2, 2), seed=5))
