"""qvision track and its peers on crowds with groups, seed by seed: what the matrix's means hide.

Run: ``python benchmarks/crowds.py --write-readme`` (about 3 minutes on two cores). Rows go
to ``benchmarks/results/crowds.jsonl`` one at a time and a rerun resumes (``--fresh``
starts over).

Inputs: walker ground truth of three kinds (a crowd of 14 walking slowly, half of them in
groups; a crowd of 16, a third in groups; a two-way pavement of 12 with groups), under the
development matrix's ``base`` and ``miss 40%`` detectors. Seeds 7300-7311 were made after
the defaults, to look for sequences where the tracker falls behind the peers (people who
leave and arrive in mid-frame beside others, friends walking side by side); since issue
24's fifth round they are development data (the motion weight was chosen on them and the
matrix). Seeds 7800-7811, the first half of the crowds 7800-7823 made for issue 24's eighth
round, are development data too (the rule that keeps friends walking side by side and
the crossings' pace term were chosen on them). Seeds 7400-7411, the same three kinds, are
held out: made after the fifth round's choice, used for nothing else. The tables give
every sequence against the best peer on that sequence, and the mean and worst.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
from _peers import PEERS
from _report import machine, tracker_benchmark_arguments, write_section
from robustness import BLENDED, against_best_peer, by_source, run_all

from qvision.problems.mot.conditions import DEVELOPMENT_MATRIX, clean_walkers, degrade

RESULTS = Path(__file__).with_name("results") / "crowds.jsonl"
SPLITS = {"crowds": range(7300, 7312), "crowds 7800": range(7800, 7812),
          "crowds held out": range(7400, 7412)}
TITLES = {"crowds": "development (the motion weight 0.3 chosen on them)",
          "crowds 7800": "development (issue 24, eighth round: the side-by-side and pace rules chosen on them)",
          "crowds held out": "held out"}
CELLS = ("base", "miss 40%")
OURS = "qvision (default)"


def crowd(seed: int):
    """``(name, ground truth)`` of crowd ``seed``: its kind is ``seed % 3``."""
    kind = seed % 3
    if kind == 0:
        return f"{seed}: 14 slow, groups 0.5", clean_walkers(seed, people=14, speed=0.003, groups=0.5)
    if kind == 1:
        return f"{seed}: 16, groups 0.3", clean_walkers(seed, people=16, speed=0.004, groups=0.3)
    return f"{seed}: pavement of 12, groups 0.4", clean_walkers(seed, frames=180, people=12, speed=0.003,
                                                                paths=2, groups=0.4)


def inputs(seeds=SPLITS["crowds"]):
    """``(cell, source, detections, ground truth)`` of every crowd ``seeds`` under every cell."""
    for seed in seeds:
        name, gt = crowd(seed)
        for c, cell in enumerate(CELLS):
            yield cell, name, degrade(gt, DEVELOPMENT_MATRIX[cell], seed=10 * seed + c), gt


def per_sequence(rows: list[dict], split: str) -> tuple[list[str], list[float]]:
    """One line per (sequence, cell): qvision against that sequence's best peer."""
    lines = ["| sequence | cell | qvision IDF1 / IDSW | --motion-weight 0.3 | best peer | its IDF1 / IDSW "
             "| ΔIDF1 | Δ, weight 0.3 |", "|---|---|---:|---:|---|---:|---:|---:|"]
    deltas, blended_deltas = [], []
    blended = {k: row for k, (row, _, _) in against_best_peer(rows, split, BLENDED).items()}
    for (source, cell), (mine, name, best) in against_best_peer(rows, split, OURS).items():
        deltas.append(100 * (mine["IDF1"] - best["IDF1"]))
        other = blended.get((source, cell))
        if other is not None:
            blended_deltas.append(100 * (other["IDF1"] - best["IDF1"]))
        shown = ("", "") if other is None else (f"{100 * other['IDF1']:.1f} / {other['IDSW']:.0f}",
                                                 f"{blended_deltas[-1]:+.1f}")
        lines.append(f"| {source} | {cell} | {100 * mine['IDF1']:.1f} / {mine['IDSW']:.0f} | {shown[0]} | {name} "
                     f"| {100 * best['IDF1']:.1f} / {best['IDSW']:.0f} | {deltas[-1]:+.1f} | {shown[1]} |")
    return lines, deltas, blended_deltas


def main(argv=None) -> int:
    parser = tracker_benchmark_arguments(__doc__.splitlines()[0])
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    rows = run_all(args, parser, RESULTS, [(split, inputs(seeds)) for split, seeds in SPLITS.items()],
                   [OURS, BLENDED, *PEERS], "crowds")
    lines = [f"Machine: {machine()}."]
    for split, seeds in SPLITS.items():
        body, deltas, blended_deltas = per_sequence(rows, split)
        lines += ["", f"**Seeds {seeds.start}-{seeds.stop - 1}, {TITLES[split]}**", "", *body]
        if deltas:
            lines += ["", f"qvision − best peer, IDF1 over {len(deltas)} sequence runs: mean {np.mean(deltas):+.1f}, "
                      f"worst {min(deltas):+.1f}, behind by more than 2 on {sum(d < -2 for d in deltas)}."]
            if blended_deltas:
                lines += ["", f"With `--motion-weight 0.3`: mean {np.mean(blended_deltas):+.1f}, worst "
                          f"{min(blended_deltas):+.1f}, behind by more than 2 on {sum(d < -2 for d in blended_deltas)}."]
            lines += ["", "By sequence, both cells:", "", *by_source(rows, split)]
    print("\n".join(lines))
    if args.write_readme:
        write_section("crowds", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
