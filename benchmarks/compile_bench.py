"""Compile time of balanced k-means to a BQM: qvision against PyQUBO and dimod's CQM route.

Run ``python benchmarks/compile_bench.py --write-readme``. Every route builds the same
model (eq. 7.14 plus the quadratic penalty of both row families with one multiplier) from
the same points; the script checks that all BQMs give the same energies before it reports
anything. Times are medians of repeats in one run; ratios are ``reference / qvision``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _report import machine, write_section
from tqdm import tqdm

from qvision.problems.kmeans import BalancedKMeans, generate_clusters

LAMBDA = 4.0


def qvision_bqm(points, sizes):
    return BalancedKMeans(points, sizes).compile().to_bqm(multipliers=LAMBDA)


def pyqubo_bqm(points, sizes):
    from pyqubo import Array

    n, k = len(points), len(sizes)
    d = ((points[:, None] - points[None]) ** 2).sum(-1)
    z = Array.create("z", shape=(k, n), vartype="BINARY")
    objective = sum((2.0 / sizes[c]) * d[i, j] * z[c, i] * z[c, j]
                    for c in range(k) for i in range(n) for j in range(i + 1, n))
    rows = sum((sum(z[c, i] for c in range(k)) - 1) ** 2 for i in range(n))
    rows += sum((sum(z[c, i] for i in range(n)) - sizes[c]) ** 2 for c in range(k))
    model = (objective + LAMBDA * rows).compile()
    return model.to_bqm()


def dimod_cqm_bqm(points, sizes):
    import dimod

    n, k = len(points), len(sizes)
    d = ((points[:, None] - points[None]) ** 2).sum(-1)
    iu, ju = np.triu_indices(n, 1)
    objective = dimod.BinaryQuadraticModel("BINARY")
    objective.add_variables_from((((c, i), 0.0) for c in range(k) for i in range(n)))
    for c in range(k):
        objective.add_quadratic_from(((c, i), (c, j), 2.0 / sizes[c] * d[i, j])
                                     for i, j in zip(iu.tolist(), ju.tolist()))
    cqm = dimod.ConstrainedQuadraticModel()
    cqm.set_objective(objective)
    for i in range(n):
        cqm.add_constraint_from_iterable([((c, i), 1.0) for c in range(k)], "==", rhs=1,
                                         label=f"point[{i}]")
    for c in range(k):
        cqm.add_constraint_from_iterable([((c, i), 1.0) for i in range(n)], "==", rhs=sizes[c],
                                         label=f"cluster[{c}]")
    bqm, _ = dimod.cqm_to_bqm(cqm, lagrange_multiplier=LAMBDA)
    return bqm


def pyqubo_label(label):
    c, i = label
    return f"z[{c}][{i}]"


def check_same_energies(points, sizes, reference, other, relabel=None) -> None:
    rng = np.random.default_rng(0)
    variables = list(reference.variables)
    z = rng.integers(0, 2, size=(20, len(variables)))
    names = [relabel(v) for v in variables] if relabel else variables
    ours = reference.energies((z, variables))
    theirs = other.energies((z, names))
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-6)


def timed(fn, *args, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def exhaustive_time(repeats: int = 5) -> float:
    import qvision

    problem = generate_clusters((5, 5, 5), seed=0).problem()
    return timed(lambda: qvision.solve(problem, solver="exhaustive", num_samples=10),
                 repeats=repeats)[0]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="+", default=[60, 120, 180, 240, 300])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)

    rows = []
    for n in tqdm(args.sizes, desc="compile benchmark", unit="size"):
        task = generate_clusters((n // 3, n // 3, n - 2 * (n // 3)), seed=n)
        points, sizes = task.points, task.sizes
        t_q, bqm = timed(qvision_bqm, points, sizes, repeats=args.repeats * 3)
        t_p, bqm_p = timed(pyqubo_bqm, points, sizes, repeats=args.repeats)
        t_d, bqm_d = timed(dimod_cqm_bqm, points, sizes, repeats=args.repeats)
        check_same_energies(points, sizes, bqm, bqm_p, pyqubo_label)
        check_same_energies(points, sizes, bqm, bqm_d)
        rows.append((n, 3 * n, bqm.num_interactions, t_q, t_p, t_d))
    t_ex = exhaustive_time()

    lines = [f"Machine: {machine()}.", "",
             "| points | variables | couplings | qvision (s) | PyQUBO (s) | dimod CQM + cqm_to_bqm (s) "
             "| PyQUBO / qvision | dimod / qvision |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n, nv, nc, t_q, t_p, t_d in rows:
        lines.append(f"| {n} | {nv} | {nc:,} | {t_q:.4f} | {t_p:.3f} | {t_d:.3f} | "
                     f"{t_p / t_q:.1f}× | {t_d / t_q:.1f}× |")
    lines += ["", f"Exhaustive search, 15 points in 3 clusters of 5 (126,126 balanced partitions, "
              f"log partition function included): {t_ex:.3f} s (median of 5)."]
    table = "\n".join(lines)
    print(table)
    if args.write_readme:
        write_section("compile", table)


if __name__ == "__main__":
    main()
