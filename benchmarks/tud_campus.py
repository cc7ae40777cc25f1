"""TUD-Campus tracked by the QUBO tracker (scip, neal, feasible-anneal) and the Hungarian
baseline.

Run: ``python benchmarks/tud_campus.py --write-readme``. Detections are the tracker output
that ships in the motmetrics wheel (test.txt) with its ids removed — 222 boxes against 359
ground-truth boxes, so at least 137 misses are fixed before any tracker runs. Metrics are
TrackEval's.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

from _report import machine, write_section

from qvision.problems.mot import evaluate, load_sequence, track_detections, write_sample

RUNS = [
    ("scip, window 20, gap 3", dict(solver="scip", window=20, max_gap=3, time_limit=60)),
    ("neal, window 20, gap 3", dict(solver="neal", window=20, max_gap=3, num_reads=500, seed=0)),
    ("neal defaults, window 20, gap 3", dict(solver="neal", window=20, max_gap=3, seed=0)),
    ("feasible-anneal, window 20, gap 3", dict(solver="feasible-anneal", window=20, max_gap=3,
                                               seed=0)),
    # gap 10 is beyond the NMP model's graph (5): the logistic similarity, trained at 10
    ("scip, window 20, gap 10, logistic", dict(solver="scip", window=20, max_gap=10, time_limit=20,
                                               model="logistic")),
    ("neal defaults, window 20, gap 10, logistic", dict(solver="neal", window=20, max_gap=10, seed=0,
                                                        model="logistic")),
    ("feasible-anneal, window 20, gap 10, logistic", dict(solver="feasible-anneal", window=20,
                                                          max_gap=10, seed=0, model="logistic")),
    ("Hungarian IoU baseline", dict(baseline="hungarian", max_gap=3)),
]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write-readme", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    with tempfile.TemporaryDirectory() as folder:
        detections, gt = load_sequence(write_sample("TUD-Campus", Path(folder) / "TUD-Campus"))
    lines = [f"Machine: {machine()}; windows on {args.workers} worker processes.", "",
             "| tracker | HOTA | MOTA | IDF1 | ID switches | FP | FN | time per frame (ms) | window statuses |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for name, params in RUNS:
        output = track_detections(detections, workers=args.workers, progress=True, **params)
        s = evaluate(gt, output.result)
        statuses = ", ".join(sorted({str(w.status) for w in output.windows})) or "–"
        lines.append(f"| {name} | {s['HOTA']:.3f} | {s['MOTA']:.3f} | {s['IDF1']:.3f} | {s['IDSW']} "
                     f"| {s['FP']} | {s['FN']} | {output.seconds_per_frame * 1000:.0f} | {statuses} |")
        print(lines[-1], flush=True)
    lines += ["", "The thesis' TUD-Campus row of Table 6.2 (Gurobi, its own MLP similarity with "
              "DG-Net appearance features, its own detections): MOTA 75.5, IDF1 75.4, FP 9, FN 72, "
              "ID switches 7. Different detections and features, so not the same experiment: our "
              "detections alone leave 137 of 359 boxes missed."]
    if args.write_readme:
        write_section("tud-campus", "\n".join(lines))


if __name__ == "__main__":
    main()
