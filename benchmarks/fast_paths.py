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
- **Lane decoding, 2000 trajectories of 50 steps** (issue 30): ``qvision.solve(problem,
  "viterbi")`` one trajectory at a time and ``qvision.viterbi_many`` on all of them,
  against a plain numpy Viterbi (max-product over each step's candidate block, the blocks
  built beforehand and not timed) and hmmlearn's compiled Viterbi (when installed; each
  trajectory as a dense HMM over the segments among its candidates, built beforehand).
  Every path must equal the list Viterbi's best (300 trajectories) and the numpy one's.
- **qvision lanes annotate --paths 0** on 2000 generated trajectories of 50 steps: wall
  time of the command, interpreter start included.
- **Exhaustive at 24 variables against a Gray-code enumeration**: the low 16 bits as one
  table, the high bits in Gray order, each chunk its predecessor plus one high bit's
  column (one axpy); energies and their minimum only, and again with log Z streamed the
  way the solver does (what exhaustive also returns).
- **Compile memory and time per coupling**: balanced k-means to a BQM at λ = 4 in a fresh
  process: peak resident memory over the process's own before compiling, against the BQM's
  ``nbytes()``; time per coupling at 1000/4 and 4000/4 points/clusters, with dimod's own
  constructor on the same couplings (``from_numpy_vectors``) as the reference.
- **Robots generator, 5000 frames**: ``generate_game`` against the frame-by-frame
  version it replaced (read from git, commit ``FORMER_GENERATOR``), same seed: the games
  must be identical array for array.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _report import machine, write_section
from tqdm import tqdm

import qvision
from qvision import BinaryProgram
from qvision.problems.kmeans import generate_clusters
from qvision.problems.mot import synthetic_scenario
from qvision.program.spaces import injection_options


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


def gray_code_lowest(program: BinaryProgram, log_partition: bool = False, low: int = 16):
    """Reference: every state's energy, the low bits as one table and the high bits in
    Gray-code order (a chunk is its predecessor with one high bit flipped: one axpy over
    the low states); the minimum, and log Z streamed per chunk when asked."""
    import math

    n = program.num_variables
    q, h = program.couplings.toarray(), program.linear
    low = min(low, n)
    bits = ((np.arange(1 << low)[:, None] >> np.arange(low)) & 1).astype(float)
    energy = np.einsum("ij,ij->i", bits @ q[:low, :low], bits) + bits @ h[:low] + program.offset
    towards = bits @ q[:low, low:]
    on = np.zeros(n - low, dtype=bool)
    best, terms = float(energy.min()), []
    if log_partition:
        terms.append(-best + math.log(float(np.exp(best - energy).sum())))
    for g in range(1, 1 << (n - low)):
        j = (g & -g).bit_length() - 1
        sign = -1.0 if on[j] else 1.0
        scalar = h[low + j] + q[low:, low + j][on].sum() + q[low + j, low:][on].sum()
        on[j] = not on[j]
        energy += sign * towards[:, j]
        energy += sign * scalar
        lowest = float(energy.min())
        best = min(best, lowest)
        if log_partition:
            terms.append(-lowest + math.log(float(np.exp(lowest - energy).sum())))
    if not log_partition:
        return best, None
    top = max(terms)
    return best, top + math.log(sum(math.exp(t - top) for t in terms))


def exhaustive_against_gray(n: int, repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(1)
    program = BinaryProgram(range(n), np.triu(rng.normal(size=(n, n)), 1), rng.normal(size=n))
    qvision.solve(program, "exhaustive", num_samples=10, max_states=1 << n)  # imports paid before timing
    t_ours, ours = timed(lambda: qvision.solve(program, "exhaustive", num_samples=10, max_states=1 << n),
                         repeats)
    t_lowest, lowest = timed(lambda: qvision.solve(program, "exhaustive", num_samples=10, max_states=1 << n,
                                                   log_partition=False), repeats)
    t_gray, (best, _) = timed(lambda: gray_code_lowest(program), repeats)
    t_gray_z, (_, log_z) = timed(lambda: gray_code_lowest(program, log_partition=True), repeats)
    np.testing.assert_allclose([ours.objective, lowest.objective], best, rtol=1e-9)
    assert abs(ours.result.info["log_partition"] - log_z) <= 1e-9 * max(1.0, abs(log_z))
    states = 1 << n
    return {"qvision": states / t_ours, "lowest": states / t_lowest, "gray": states / t_gray,
            "gray_z": states / t_gray_z}


def lane_decoding(count: int, steps: int, repeats: int) -> dict[str, float]:
    from qvision.problems.lanes.generator import drive_many, urban_map
    from qvision.problems.lanes.model import LaneAssignment
    from qvision.program.chain import viterbi_many

    world = urban_map()
    problems = [LaneAssignment(world.lane_map, t.positions)
                for t in drive_many(world, count, seed=30, steps=steps)]
    chains = [p.chain() for p in problems]
    blocks = [chain.blocks() for chain in chains]

    def numpy_viterbi():
        paths = []
        for unary, transitions in blocks:
            cost, back = unary[0], []
            for t, block in enumerate(transitions):
                total = cost[:, None] + block
                back.append(total.argmin(axis=0))
                cost = total.min(axis=0) + unary[t + 1]
            path = [int(cost.argmin())]
            for pointers in reversed(back):
                path.append(int(pointers[path[-1]]))
            paths.append(path[::-1])
        return paths

    qvision.solve(problems[0], solver="viterbi")  # the plugin loaded before timing
    t_numpy, reference = timed(numpy_viterbi, repeats)
    t_solve, solved = timed(lambda: [p.choices(qvision.solve(p, solver="viterbi").best_sample)[0]
                                     for p in problems], repeats)
    t_batch, (batch, _) = timed(lambda: viterbi_many(chains), repeats)
    for k, (chain, path) in enumerate(zip(chains, reference)):
        assert solved[k].tolist() == path == batch[k, :chain.num_steps].tolist(), k
        if k < 300:
            assert chain.best_paths(1)[0][0].tolist() == path, k
    out = {"numpy": count / t_numpy, "solve": count / t_solve, "batch": count / t_batch}
    try:
        from hmmlearn import _hmmc
    except ImportError:
        return out
    dense = []
    for problem, chain in zip(problems, chains):  # each trajectory's HMM over its candidate segments
        states, where = np.unique(problem.segment, return_inverse=True)
        emission = np.full((problem.num_steps, len(states)), -np.inf)
        emission[problem.step, where] = -chain.unary
        weights = np.full((len(states), len(states)), problem.alpha)
        connected = problem.transitions[states][:, states].toarray()
        weights[connected > 0] = connected[connected > 0]
        dense.append((np.ones(len(states)), weights, emission, states))
    t_hmm, decoded = timed(lambda: [_hmmc.viterbi(start, weights, emission)
                                    for start, weights, emission, _ in dense], repeats)
    differ = 0
    for (_, _, _, states), (log_p, path_states), chain, path, problem in zip(dense, decoded, chains, reference,
                                                                             problems):
        assert abs(log_p + chain.cost(path)[0]) <= 1e-9 * max(1.0, abs(log_p))  # the same optimum
        differ += not (states[path_states] == problem.segment[problem.offsets[:-1] + np.asarray(path)]).all()
    out["hmmlearn"], out["hmmlearn_ties"] = count / t_hmm, differ  # an equal-cost path, tie broken otherwise
    return out


def annotate_command(count: int, steps: int) -> float:
    """Trajectories per minute of ``qvision lanes annotate --paths 0``, wall time."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        data = Path(folder) / "city"
        run = [sys.executable, "-m", "qvision.cli", "lanes"]
        subprocess.run([*run, "generate", "--out", str(data), "--trajectories", str(count), "--steps",
                        str(steps), "--seed", "31"], check=True, capture_output=True)
        start = time.perf_counter()
        subprocess.run([*run, "annotate", str(data), "--paths", "0", "--out", str(data / "out.json")],
                       check=True, capture_output=True)
        return count / (time.perf_counter() - start) * 60


COMPILE_PROBE = """
import ctypes, gc, json, sys, time
import numpy as np, dimod
from qvision.problems.kmeans import BalancedKMeans, generate_clusters

def rss(field):
    for line in open("/proc/self/status"):
        if line.startswith(field):
            return int(line.split()[1]) * 1024

n, k = int(sys.argv[1]), int(sys.argv[2])
data = generate_clusters((n // k,) * k, seed=0)
BalancedKMeans(data.points[:40], [10] * 4).compile().to_bqm(multipliers=4.0)  # imports first
gc.collect(); ctypes.CDLL("libc.so.6").malloc_trim(0)
open("/proc/self/clear_refs", "w").write("5")  # the peak from here on
base = rss("VmRSS:")
start = time.perf_counter()
program = BalancedKMeans(data.points, data.sizes).compile()
bqm = program.to_bqm(multipliers=4.0)
elapsed = time.perf_counter() - start
peak = rss("VmHWM:") - base
couplings = bqm.num_interactions
rows, columns, values = (np.asarray(a) for a in bqm.to_numpy_vectors()[1])
linear = np.zeros(bqm.num_variables)
del program, bqm
gc.collect()
start = time.perf_counter()
reference = dimod.BinaryQuadraticModel.from_numpy_vectors(linear, (rows, columns, values), 0.0, "BINARY")
dimod_time = time.perf_counter() - start
size = reference.nbytes()
del reference, rows, columns, values
gc.collect()
# qvision's own part: the same compile and blocks, each block's arrays made as to_bqm makes
# them, but not handed to dimod
from qvision.program.penalties import BQM_COLUMN_TILE
start = time.perf_counter()
program = BalancedKMeans(data.points, data.sizes).compile()
blocks, linear_of, _ = program.penalised_blocks(4.0)
for first, block in blocks:
    block_rows = np.repeat(np.arange(first, first + block.shape[0], dtype=np.int32), np.diff(block.indptr))
    block_columns = block.indices.astype(np.int32, copy=False)
    tiled = np.argsort(block_columns // BQM_COLUMN_TILE, kind="stable")
    block_rows[tiled], block_columns[tiled], block.data[tiled]
linear_of()
own = time.perf_counter() - start
print(json.dumps({"peak": peak, "bqm": size, "time": elapsed, "dimod": dimod_time, "own": own,
                  "couplings": couplings}))
"""


def compile_memory(n: int, k: int) -> dict[str, float]:
    import json
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", COMPILE_PROBE, str(n), str(k)], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


FORMER_GENERATOR = "8cae847"  # the last commit with the frame-by-frame robots generator


def robots_generator(frames: int, seed: int) -> dict[str, float] | None:
    import subprocess
    import sys
    import types

    from qvision.problems.robots.synthetic import GameSettings, generate_game

    source = subprocess.run(["git", "show", f"{FORMER_GENERATOR}:problems/robots/synthetic.py"],
                            capture_output=True, text=True)
    if source.returncode:  # a copy without that history: nothing to compare with
        return None
    former = types.ModuleType("former_synthetic")
    former.__package__ = "qvision.problems.robots"
    sys.modules[former.__name__] = former
    exec(compile(source.stdout.replace("from .game import", "from qvision.problems.robots.game import"),
                 "former_synthetic", "exec"), former.__dict__)
    settings = GameSettings(frames=frames)
    t_old, old = timed(lambda: former.generate_game(seed, settings), 1)
    t_new, new = timed(lambda: generate_game(seed, settings), 3)
    for part in ("tracklets", "truth", "log"):
        a, b = vars(getattr(old, part)), vars(getattr(new, part))
        assert all(np.array_equal(a[key], b[key]) for key in a if isinstance(a[key], np.ndarray)), part
    return {"former": t_old, "now": t_new}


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

    lanes = lane_decoding(2000, 50, args.repeats)
    annotate_rate = annotate_command(2000, 50)
    gray = exhaustive_against_gray(24, args.repeats)
    memory = {size: compile_memory(*size) for size in tqdm(((1000, 4), (2000, 4), (4000, 4)),
                                                           desc="compile probes", unit="size")}
    generator = robots_generator(5000, 41)
    rates = exhaustive_rates(20, args.repeats)
    doubling = exhaustive_against_doubling(24, args.repeats)
    t_lazy, t_eager = mot_compile(20, 5, args.repeats)
    calls = lagrange_calls((30, 45, 60), (0, 1, 2))

    per_minute = {name: rate * 60 for name, rate in lanes.items()}
    lines = [f"Machine: {machine()}.", "",
             "| lane decoding, 2000 trajectories × 50 steps | trajectories / min | against plain numpy Viterbi |",
             "|---|---:|---:|"]
    names = {"solve": '`qvision.solve(problem, "viterbi")`, one at a time', "batch": "`qvision.viterbi_many`, all at once",
             "numpy": "plain numpy Viterbi (blocks built beforehand)",
             "hmmlearn": "hmmlearn's compiled Viterbi (dense HMM over the candidate segments, built beforehand)"}
    for name in ("solve", "batch", "numpy", "hmmlearn"):
        if name in lanes:
            lines.append(f"| {names[name]} | {per_minute[name]:,.0f} | {lanes[name] / lanes['numpy']:.2f}× |")
    ties = (f" hmmlearn finds the same optimum on every trajectory (its path differs on {lanes['hmmlearn_ties']}, "
            "where equal-cost paths tie)." if "hmmlearn" in lanes else "")
    lines += ["", f"Every path equals the numpy Viterbi's, and on 300 trajectories the list Viterbi's best.{ties} "
              f"Target: `qvision.solve` ≥ 0.5× numpy (**{lanes['solve'] / lanes['numpy']:.2f}×**). "
              f"`qvision lanes annotate --paths 0` on 2000 trajectories of 50 steps, wall time with the "
              f"interpreter's start: **{annotate_rate:,.0f} trajectories / min** (target ≥ 20,000).", ""]
    lines += ["| exhaustive, 24 dense variables | states / s | reference / qvision |", "|---|---:|---:|",
              f"| qvision, 10 lowest states (`log_partition=False`) | {gray['lowest']:.3g} | "
              f"**{gray['gray'] / gray['lowest']:.2f}×** against Gray code, energies and minimum "
              f"({gray['gray']:.3g}; target ≤ 2×) |",
              f"| qvision at its default, 10 lowest states and log Z | {gray['qvision']:.3g} | "
              f"**{gray['gray_z'] / gray['qvision']:.2f}×** against Gray code with log Z streamed as the solver "
              f"does ({gray['gray_z']:.3g}) |", "",
              "The exponential of every state's energy (log Z) is most of a pass: an energies-only count skips it. "
              "Without it in the pass, a posterior still gets log Z from the enumeration, by one more pass.", ""]
    lines += ["| compile k-means to a BQM (λ = 4) | couplings | peak memory / BQM | ns per coupling | "
              "of which qvision's own work | dimod's constructor alone |", "|---|---:|---:|---:|---:|---:|"]
    for (n, k), m in memory.items():
        lines.append(f"| {n} points, {k} clusters | {m['couplings']:,} | {m['peak'] / m['bqm']:.2f}× "
                     f"(+{m['peak'] / 2**20:.0f} MiB for {m['bqm'] / 2**20:.0f} MiB) | "
                     f"{m['time'] / m['couplings'] * 1e9:.0f} | {m['own'] / m['couplings'] * 1e9:.0f} | "
                     f"{m['dimod'] / m['couplings'] * 1e9:.0f} |")
    small, large = memory[(1000, 4)], memory[(4000, 4)]

    def growth(key):
        return (large[key] / large["couplings"]) / (small[key] / small["couplings"])

    lines += ["", f"Peak memory target ≤ 1.5× the BQM at 2000/4 (**{memory[(2000, 4)]['peak'] / memory[(2000, 4)]['bqm']:.2f}×**); "
              f"time per coupling at 4000 points against 1000: **{growth('time'):.2f}×** (target ≤ 1.2×); "
              f"qvision's own work per coupling (compile and the blocks, without dimod) {growth('own'):.2f}×, dimod's "
              f"own constructor on the same couplings {growth('dimod'):.2f}×.", ""]
    if generator is not None:
        lines += [f"Robots generator, 5000 frames (seed 41): {generator['now']:.2f} s against "
                  f"{generator['former']:.2f} s for the frame-by-frame version of commit {FORMER_GENERATOR} "
                  f"(**{generator['former'] / generator['now']:.1f}×**, target ≥ 3×), the games identical.", ""]
    lines += ["| exhaustive, 20 dense variables | states / s | qvision / it |",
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
