"""What the dimod adapter costs: neal through ``qvision.sampler("neal")`` against
dwave-samplers' ``SimulatedAnnealingSampler`` called directly, same BQM and parameters.

Both sample the same random sparse BQMs (200 to 1000 variables) with the same ``num_reads``,
``num_sweeps``, ``beta_range`` and ``seed``; the adapter adds parameter checks, the size
guard and, for longer runs, reads in batches of half a second (so Ctrl-C is answered
between them). The table gives the median of ``--repeat`` runs of each, interleaved, the
ratio of medians and of the fastest runs (the least disturbed by other load); target: at
most 1.05.

    python benchmarks/adapter.py [--repeat 5] [--write-readme]
"""

from __future__ import annotations

import argparse
import statistics
import time

import dimod
import numpy as np
from _report import machine, write_section
from dwave.samplers import SimulatedAnnealingSampler

import qvision

SIZES = (200, 500, 1000)
PARAMS = {"num_reads": 50, "num_sweeps": 500, "beta_range": [0.1, 5.0], "seed": 3}


def random_bqm(n: int, seed: int) -> dimod.BinaryQuadraticModel:
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(0, n, size=(2, 4 * n))
    keep = rows != cols
    return dimod.BinaryQuadraticModel.from_numpy_vectors(
        rng.normal(size=n), (rows[keep], cols[keep], rng.normal(size=keep.sum())), 0.0, dimod.BINARY)


def timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args()
    direct, adapted = SimulatedAnnealingSampler(), qvision.sampler("neal")
    lines = ["| variables | direct (s, median) | through qvision.sampler (s, median) | ratio of medians "
             "| ratio of fastest runs | lowest energy: direct / adapter |", "|---:|---:|---:|---:|---:|---:|"]
    for n in SIZES:
        bqm = random_bqm(n, seed=n)
        # (the adapter anneals with an interrupt check, which seeds its reads differently)
        lowest = (direct.sample(bqm, **PARAMS).first.energy, adapted.sample(bqm, **PARAMS).first.energy)
        times = {"direct": [], "adapted": []}
        for _ in range(args.repeat):  # interleaved, so that machine load falls on both alike
            times["direct"].append(timed(lambda: direct.sample(bqm, **PARAMS)))
            times["adapted"].append(timed(lambda: adapted.sample(bqm, **PARAMS)))
        a, b = statistics.median(times["direct"]), statistics.median(times["adapted"])
        fastest = min(times["adapted"]) / min(times["direct"])
        lines.append(f"| {n} | {a:.3f} | {b:.3f} | {b / a:.3f} | {fastest:.3f} | {lowest[0]:.2f} / {lowest[1]:.2f} |")
        print(lines[-1], flush=True)
    table = "\n".join(lines)
    if args.write_readme:
        write_section("adapter", f"## The dimod adapter's cost (issue 25)\n\n`python benchmarks/adapter.py "
                      f"--write-readme`: neal with {PARAMS}, median of {args.repeat} interleaved runs "
                      f"each, on {machine()}.\n\n{table}")


if __name__ == "__main__":
    main()
