"""End-to-end wall time of ``qvision track`` per frame, interpreter start and model load
included, beside a peer tracker run the same way (a fresh interpreter reading the same file).

Run: ``python benchmarks/track_speed.py --write-readme``. Inputs: TUD-Stadtmitte's shipped
tracker output and Stadtmitte ground truth under two matrix cells (held-out data: nothing
was tuned on it; timing only). Each command runs five times; the median counts. The peer
is motpy (``motpy, min 1 step alive, max staleness 2``), the fastest of the peers to import.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from _report import machine, write_section
from startup import wall

from qvision.problems.mot import read_mot, sample_sequence, strip_ids, write_mot
from qvision.problems.mot.conditions import DEVELOPMENT_MATRIX, degrade

RUNS = 5
PEER = """
import sys, numpy as np, motpy
sys.path.insert(0, {here!r})
from _peers import run_peer
from qvision.problems.mot import read_mot
run_peer("motpy, min 1 step alive, max staleness 2", read_mot({path!r}))
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)
    gt = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    inputs = {"TUD-Stadtmitte tracker output": strip_ids(read_mot(sample_sequence("TUD-Stadtmitte")["test"]))}
    for k, cell in enumerate(("miss 40%", "misses 35%, constant, FP near")):
        inputs[f"TUD-Stadtmitte, {cell}"] = degrade(gt, DEVELOPMENT_MATRIX[cell], seed=9100 + k)
    lines = [f"Machine: {machine()}.", "",
             "| detections | frames | qvision track (ms/frame, wall) | motpy, same way (ms/frame) | ratio |",
             "|---|---:|---:|---:|---:|"]
    here = str(Path(__file__).parent)
    with tempfile.TemporaryDirectory() as folder:
        for name, detections in inputs.items():
            path = str(Path(folder) / "det.txt")
            write_mot(path, detections, force=True)
            frames = detections.frame_range[1] - detections.frame_range[0] + 1
            ours = wall([sys.executable, "-m", "qvision.cli", "track", path], RUNS) * 1000 / frames
            peer = wall([sys.executable, "-c", PEER.format(here=here, path=path)], RUNS) * 1000 / frames
            lines.append(f"| {name} | {frames} | {ours:.1f} | {peer:.1f} | {ours / peer:.2f} |")
            print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.write_readme:
        write_section("speed", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
