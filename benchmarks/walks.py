"""How far a call walks through the code base: the repository files it enters and how often
it crosses from one file to another.

A ``sys.setprofile`` hook sees every Python call and return; a call whose code lives in one
of the repository's ``.py`` files (``qvision/``, ``plugins/``, ``problems/``) counts, and a
*cross-file call* is such a call made from another repository file. Calls into libraries
(numpy, dimod) and back do not count: what is measured is the house's own plan. Each call
is warmed once first, so imports and caches are not counted (issue 53's targets: a warm neal
solve of a 12-point balanced k-means in at most 12 files and 60 cross-file calls;
``track_detections`` on TUD-Campus's tracker output in at most 25 files and 300).

    python benchmarks/walks.py [--write-readme]
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from _report import write_section

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = tuple(str(ROOT / name) + "/" for name in ("qvision", "plugins", "problems"))


def walk(call: Callable[[], object]) -> tuple[Counter, int]:
    """The repository files ``call`` enters (with their call counts) and its cross-file calls."""
    files: Counter = Counter()
    crossings = 0
    stack: list[str | None] = []

    def hook(frame, event, _arg):
        nonlocal crossings
        if event == "call":
            path = frame.f_code.co_filename
            own = path if path.startswith(FOLDERS) else None
            if own is not None:
                files[own] += 1
                caller = next((p for p in reversed(stack) if p is not None), None)
                if caller is not None and caller != own:
                    crossings += 1
            stack.append(own)
        elif event == "return" and stack:
            stack.pop()

    sys.setprofile(hook)
    try:
        call()
    finally:
        sys.setprofile(None)
    return files, crossings


def kmeans_solve() -> Callable[[], object]:
    import numpy as np

    import qvision
    from qvision.problems.kmeans import BalancedKMeans

    problem = BalancedKMeans(np.random.default_rng(0).normal(size=(12, 2)), sizes=(4, 4, 4))
    return lambda: qvision.solve(problem, solver="neal", num_reads=100, seed=1)


def tud_campus_track() -> Callable[[], object]:
    from qvision.problems.mot import track_detections
    from qvision.problems.mot.motchallenge import read_mot, sample_sequence, strip_ids

    detections = strip_ids(read_mot(sample_sequence("TUD-Campus")["test"], clip=True))
    return lambda: track_detections(detections, workers=0, progress=False)


CALLS = {
    "qvision.solve(12-point balanced k-means, solver='neal')": (kmeans_solve, 12, 60),
    "track_detections(TUD-Campus tracker output)": (tud_campus_track, 25, 300),
}


def relative(path: str) -> str:
    return str(Path(path).relative_to(ROOT))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write-readme", action="store_true")
    parser.add_argument("--files", action="store_true", help="list the files each call enters")
    args = parser.parse_args()
    lines = ["| call | files entered | target | cross-file calls | target |", "|---|---:|---:|---:|---:|"]
    for name, (build, file_target, crossing_target) in CALLS.items():
        call = build()
        call()  # warm: imports, caches and lazy modules are not part of the walk
        files, crossings = walk(call)
        lines.append(f"| `{name}` | {len(files)} | ≤ {file_target} | {crossings} | ≤ {crossing_target} |")
        if args.files:
            print(name)
            for path, count in sorted(files.items(), key=lambda item: -item[1]):
                print(f"  {count:6d}  {relative(path)}")
    table = "\n".join(lines)
    print(table)
    if args.write_readme:
        write_section("walks", "## How far a call walks (issue 53)\n\n`python benchmarks/walks.py "
                      "--write-readme`: the repository files a warm call enters and the calls "
                      "from one of them into another, counted by a `sys.setprofile` hook.\n\n"
                      f"{table}")


if __name__ == "__main__":
    main()
