"""The fast paths of issue 10, each as a ratio against a reference run in the same process.

Run ``python benchmarks/fast_paths.py --write-readme``.

- **Exhaustive, 20 dense variables**: states per second of ``exhaustive`` (split low/high
  evaluation) against building every state's bit row and multiplying it (what the solver
  did before, and what a plain numpy version does) and against dimod's ``ExactSolver``; all
  three must agree on the ground-state energy first.
- **Exhaustive, 24 dense variables** against the fastest numpy reference there is: every
  state's energy by doubling (bit ``k`` added to all states of bits ``< k`` at once, the
  one-flip update of a Gray-code enumeration done a block at a time), energies only; the
  solver also keeps its lowest states and log Z, which must equal ``logsumexp`` over the
  reference's energies to 1e-9.
- **MOT compile, 20 frames x 5 detections**: ``FrameAssignmentMOT.compile`` against the
  same compile plus the per-frame feasible-space enumeration it used to build eagerly
  (the lazy one is built only for ``exhaustive``, once per distinct detection count).
- **Lagrange solver calls**: sampler runs of ``neal`` + ``lagrange`` at its defaults
  against the former flow (the first solve discarded, only the ``near`` share merged), on
  the same balanced k-means tasks and seeds; the objectives must be equal.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from tqdm import tqdm

import qvision
from _report import machine, write_section
from qvision import BinaryProgram
from qvision.problems.kmeans import generate_clusters
from qvision.problems.mot import synthetic_scenario
from qvision.spaces import injection_options


def timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def naive_lowest(program: BinaryProgram, chunk_size: int = 1 << 16) -> float:
    """Reference: every state's bit row, then the objective as two products."""
    n = program.num_variables
    powers = np.arange(n, dtype=np.int64)
    best = np.inf
    for lo in range(0, 1 << n, chunk_size):
        z = ((np.arange(lo, min(lo + chunk_size, 1 << n))[:, None] >> powers) & 1).astype(float)
        best = min(best, float(program.objective(z).min()))
    return best


def exhaustive_rates(n: int, repeats: int) -> dict[str, float]:
    import dimod

    rng = np.random.default_rng(0)
    program = BinaryProgram(range(n), np.triu(rng.normal(size=(n, n)), 1), rng.normal(size=n))
    t_ours, ours = timed(lambda: qvision.solve(program, "exhaustive", num_samples=10).objective,
                         repeats)
    t_naive, naive = timed(lambda: naive_lowest(program), repeats)
    bqm = program.objective_bqm()
    t_dimod, exact = timed(lambda: dimod.ExactSolver().sample(bqm).first.energy, 1)
    np.testing.assert_allclose([naive, exact], ours, rtol=1e-9)
    states = 1 << n
    return {"qvision": states / t_ours, "naive numpy": states / t_naive,
            "dimod ExactSolver": states / t_dimod}


def doubling_energies(program: BinaryProgram) -> np.ndarray:
    """Reference: the energy of every state (bit k of the index is z_k), bit by bit:
    the states with bit k set are those without it plus h_k and its couplings to them."""
    q = program.couplings.toarray()
    h = program.linear
    energies = np.array([program.offset])
    for k in range(program.num_variables):
        to_k = np.zeros(1)  # Σ_{j<k} q_jk z_j over the states of bits < k, built the same way
        for j in range(k):
            to_k = np.concatenate([to_k, to_k + q[j, k]])
        energies = np.concatenate([energies, energies + h[k] + to_k])
    return energies


def exhaustive_against_doubling(n: int, repeats: int) -> dict[str, float]:
    from scipy.special import logsumexp

    rng = np.random.default_rng(1)
    program = BinaryProgram(range(n), np.triu(rng.normal(size=(n, n)), 1), rng.normal(size=n))
    t_ours, ours = timed(lambda: qvision.solve(program, "exhaustive", num_samples=10, max_states=1 << n), repeats)
    t_ref, energies = timed(lambda: doubling_energies(program), repeats)
    np.testing.assert_allclose(ours.objective, energies.min(), rtol=1e-9)
    log_z = float(logsumexp(-energies))
    assert abs(ours.result.info["log_partition"] - log_z) <= 1e-9, (ours.result.info["log_partition"], log_z)
    return {"qvision": (1 << n) / t_ours, "doubling": (1 << n) / t_ref, "log_z_error":
            abs(ours.result.info["log_partition"] - log_z)}


def mot_compile(frames: int, detections: int, repeats: int) -> tuple[float, float]:
    problem = synthetic_scenario(frames, detections, seed=0).problem

    def eager():  # what compile used to build for every solver: each frame's options
        program = problem.compile()
        space = program.feasible_space
        return program, [injection_options(d, space.num_tracks) for d in space.detections_per_frame]

    t_lazy, _ = timed(problem.compile, repeats)
    t_eager, _ = timed(eager, repeats)
    return t_lazy, t_eager


def lagrange_calls(sizes, seeds) -> list[tuple[int, int, float, int, int]]:
    rows = []
    for n in tqdm(sizes, desc="lagrange calls", unit="size"):
        for seed in seeds:
            problem = generate_clusters((n // 3,) * 3, seed=seed).problem()
            new = qvision.solve(problem, "neal", seed=seed, post="lagrange")
            old = qvision.solve(problem, "neal", seed=seed, multipliers="provable",
                                post="lagrange", post_params={"lagrange": {"merge": "near"}})
            assert not old.lagrange["reused_first_solve"]
            rows.append((n, seed, new.objective - old.objective,
                         new.lagrange["solver_calls"], old.lagrange["solver_calls"] + 1))
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)

    rates = exhaustive_rates(20, args.repeats)
    doubling = exhaustive_against_doubling(24, args.repeats)
    t_lazy, t_eager = mot_compile(20, 5, args.repeats)
    calls = lagrange_calls((30, 45, 60), (0, 1, 2))

    lines = [f"Machine: {machine()}.", "",
             "| exhaustive, 20 dense variables | states / s | qvision / it |",
             "|---|---:|---:|"]
    for name, rate in rates.items():
        lines.append(f"| {name} | {rate:.3g} | {rates['qvision'] / rate:.1f}× |")
    lines += ["", f"Exhaustive at 24 dense variables: {doubling['qvision']:.3g} states/s against "
              f"{doubling['doubling']:.3g} for every state's energy by doubling in numpy (energies only; "
              f"**{doubling['doubling'] / doubling['qvision']:.2f}×** its time per state, target ≤ 2×); "
              f"log Z equal to logsumexp over those energies within {doubling['log_z_error']:.1e}."]
    lines += ["", f"MOT compile, 20 frames × 5 detections: {t_lazy * 1e3:.2f} ms; with the "
              f"former eager per-frame enumeration {t_eager * 1e3:.1f} ms "
              f"(**{t_eager / t_lazy:.0f}×**).", "",
              "| k-means points | seed | objective new − former | sampler runs, new | former |",
              "|---:|---:|---:|---:|---:|"]
    for n, seed, diff, new, old in calls:
        lines.append(f"| {n} | {seed} | {diff:.3g} | {new} | {old} |")
    total_new, total_old = sum(r[3] for r in calls), sum(r[4] for r in calls)
    lines += ["", f"Lagrange: {total_old} sampler runs before, {total_new} now "
              f"(**{total_old / total_new:.2f}× fewer**), same objective on "
              f"{sum(abs(r[2]) < 1e-9 for r in calls)} of {len(calls)} tasks."]
    table = "\n".join(lines)
    print(table)
    if args.write_readme:
        write_section("fast-paths", table)


if __name__ == "__main__":
    main()
