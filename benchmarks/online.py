"""IDF1 of ``qvision track --online`` against its latency, beside the offline tracker.

Run: ``python benchmarks/online.py --write-readme`` (a few minutes on two cores). Inputs are
development data only: TUD-Campus's shipped tracker output, and TUD-Campus and two walker
sequences under matrix cells (seeds 7500+, used for nothing else). The latency is the
frames a frame waits before its tracks are given out; solves run every latency // 3 frames.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

from _report import machine, write_section

from qvision.problems.mot import (
    evaluate,
    read_mot,
    sample_sequence,
    strip_ids,
    track_detections,
)
from qvision.problems.mot.conditions import (
    DEVELOPMENT_MATRIX,
    degrade,
    development_sources,
)
from qvision.problems.mot.online_tracker import track_online

LATENCIES = (10, 30, 60)


def inputs():
    sources = development_sources()
    campus = sample_sequence("TUD-Campus")
    yield "TUD-Campus tracker output", strip_ids(read_mot(campus["test"])), read_mot(campus["gt"])
    for k, (source, cell) in enumerate((("TUD-Campus", "base"), ("walkers 7100", "miss 25%"),
                                        ("walkers 7101", "misses 35%, constant, FP near"))):
        gt = sources[source]
        yield f"{source}, {cell}", degrade(gt, DEVELOPMENT_MATRIX[cell], seed=7500 + k), gt


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    lines = [f"Machine: {machine()}.", "",
             "| input | offline IDF1 | " + " | ".join(f"latency {n}: IDF1 (ms/frame)" for n in LATENCIES) + " |",
             "|---|---:|" + "---:|" * len(LATENCIES)]
    for name, detections, gt in inputs():
        frames = detections.frame_range[1] - detections.frame_range[0] + 1
        offline = evaluate(gt, track_detections(detections, progress=False).result)["IDF1"]
        cells = []
        for latency in LATENCIES:
            start = time.perf_counter()
            streamed = track_online(detections, latency)
            ms = 1000 * (time.perf_counter() - start) / frames
            cells.append(f"{100 * evaluate(gt, streamed)['IDF1']:.1f} ({ms:.0f})")
        lines.append(f"| {name} | {100 * offline:.1f} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.write_readme:
        write_section("online", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
