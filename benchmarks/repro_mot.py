"""Reproduction of thesis Figs. 6.2 and 6.4: fixed against tuned penalty multipliers.

Run ``python benchmarks/repro_mot.py --write-readme``. The synthetic task of 6.4.1 —
3 detections over 5 frames, 4 tracks, Δf_max = 3 — for σ ∈ {0.2, …, 1.0}; simulated
annealing (``neal``, 4096 reads per point). For each σ: the probability of measuring the
optimum (a read that is feasible with the optimal objective, which SCIP proves) over a grid
of one fixed λ for every row, and over λ_off with the per-row multipliers that ``lagrange``
tunes from λ_b = 0.5. Rows are appended to ``benchmarks/results/repro_mot.jsonl`` as they
finish (a rerun resumes); figures go to ``benchmarks/figures/``.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from _report import machine, pyplot, write_section
from tqdm import tqdm

import qvision
from qvision.bench import append_row, read_rows
from qvision.problems.mot import synthetic_scenario

HERE = Path(__file__).parent
RESULTS = HERE / "results" / "repro_mot.jsonl"
FIGURES = HERE / "figures"
SIGMAS = (0.2, 0.4, 0.6, 0.8, 1.0)
FIXED = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
OFFSETS = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0)
READS = 4096


def optimum_share(result, optimum) -> float:
    hit = result.feasible & np.isclose(result.objectives, optimum, rtol=1e-9, atol=1e-9)
    return float(result.num_occurrences[hit].sum() / result.num_reads)


def run(reads: int, seed: int, progress: bool = True) -> list[dict]:
    rows = read_rows(RESULTS, required="sigma")
    done = {(r["sigma"], r["kind"], r["value"]) for r in rows}
    for k, sigma in enumerate(tqdm(SIGMAS, desc="sigma", disable=not progress)):
        problem = synthetic_scenario(5, 3, sigma=sigma, max_gap=3, num_tracks=4, seed=seed + k).problem
        optimum = qvision.solve(problem, solver="scip").objective
        params = {"num_reads": reads, "seed": seed}
        for lam in FIXED:
            if (sigma, "fixed", lam) in done:
                continue
            result = qvision.solve(problem, solver="neal", multipliers=lam, **params).result
            row = {"sigma": sigma, "kind": "fixed", "value": lam, "optimum": optimum,
                   "p_optimum": optimum_share(result, optimum),
                   "energies": np.round(result.energies, 3).tolist() if sigma == 0.6 else None}
            append_row(RESULTS, row)
            rows.append(row)
        if all((sigma, "tuned", off) in done for off in OFFSETS):
            continue
        tuned = qvision.solve(problem, solver="neal", **params, post=["lagrange"],
                              post_params={"lagrange": {"base": 0.5}})
        multipliers = np.array(tuned.lagrange["multipliers"])
        for off in OFFSETS:
            if (sigma, "tuned", off) in done:
                continue
            result = qvision.solve(problem, solver="neal", multipliers=multipliers + off, **params).result
            row = {"sigma": sigma, "kind": "tuned", "value": off, "optimum": optimum,
                   "p_optimum": optimum_share(result, optimum),
                   "iterations": tuned.lagrange["iterations"],
                   "energies": np.round(result.energies, 3).tolist() if sigma == 0.6 else None}
            append_row(RESULTS, row)
            rows.append(row)
    return rows


def figures(rows) -> None:
    plt = pyplot()

    fig, (ax_fixed, ax_tuned) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for sigma in SIGMAS:
        for ax, kind in ((ax_fixed, "fixed"), (ax_tuned, "tuned")):
            sel = sorted((r["value"], r["p_optimum"]) for r in rows if r["sigma"] == sigma and r["kind"] == kind)
            if sel:
                ax.plot(*zip(*sel), "o-", label=f"σ = {sigma}")
    ax_fixed.set(xlabel="fixed λ", ylabel="probability of the optimum", title="Fig. 6.2: one λ")
    ax_tuned.set(xlabel="λ_off", title="Fig. 6.4: tuned λ_i (λ_b = 0.5) + λ_off")
    ax_fixed.legend()
    fig.tight_layout()
    fig.savefig(FIGURES / "mot_multipliers.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for kind in ("fixed", "tuned"):
        sel = [r for r in rows if r["sigma"] == 0.6 and r["kind"] == kind and r["energies"]]
        if sel:
            best = max(sel, key=lambda r: r["p_optimum"])
            label = f"{kind} ({'λ' if kind == 'fixed' else 'λ_off'} = {best['value']})"
            ax.hist(best["energies"], bins=60, alpha=0.6, label=label)
            ax.axvline(best["optimum"], color="k", lw=1)
    ax.set(xlabel="energy of the read", ylabel="reads", title="energies at σ = 0.6 (optimum: line)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(FIGURES / "mot_energies_sigma_0.6.png", dpi=110)
    plt.close(fig)


def table(rows) -> str:
    lines = ["| σ | optimum (energy) | best fixed λ | p(optimum) | best λ_off (tuned) | p(optimum) | "
             "tuned ≥ fixed |", "|---:|---:|---:|---:|---:|---:|---|"]
    for sigma in SIGMAS:
        fixed = [r for r in rows if r["sigma"] == sigma and r["kind"] == "fixed"]
        tuned = [r for r in rows if r["sigma"] == sigma and r["kind"] == "tuned"]
        if not fixed or not tuned:
            continue
        bf, bt = max(fixed, key=lambda r: r["p_optimum"]), max(tuned, key=lambda r: r["p_optimum"])
        lines.append(f"| {sigma} | {bf['optimum']:.2f} | {bf['value']} | {bf['p_optimum']:.3f} | "
                     f"{bt['value']} | {bt['p_optimum']:.3f} | "
                     f"{'yes' if bt['p_optimum'] >= bf['p_optimum'] else 'no'} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reads", type=int, default=READS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    FIGURES.mkdir(exist_ok=True)
    rows = run(args.reads, args.seed)
    figures(rows)
    text = "\n".join([f"Machine: {machine()}. neal, {args.reads} reads per point, one task per σ "
                      f"(seeds {args.seed}–{args.seed + len(SIGMAS) - 1}).", "", table(rows), "",
                      "Figures: `figures/mot_multipliers.png` (Figs. 6.2 and 6.4), "
                      "`figures/mot_energies_sigma_0.6.png` (the energy histograms)."])
    print(text)
    if args.write_readme:
        write_section("repro-mot", text)


if __name__ == "__main__":
    main()
