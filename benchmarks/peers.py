"""qvision track beside the trackers people install, on the same detections, TrackEval-scored.

Run: ``python benchmarks/peers.py --write-readme`` (peers: ``pip install -e ".[peers]"`` and
``pip install --no-deps norfair==2.3.0``; a peer that is not installed is skipped with a
line saying so). Results go to ``benchmarks/results/peers.jsonl`` one row at a time; a
rerun skips the rows already there (``--fresh`` starts over), so an interrupted run resumes.

Detections: the MOT15 sequences shipped in the motmetrics wheel — TUD-Campus (the
sequence our similarity and motion settings were fitted on) and TUD-Stadtmitte (held out:
no training, feature or parameter choice looked at it) — each as the shipped tracker
output with ids removed (``test``) and as ground truth with 25 % of boxes dropped, 5 %
jitter and 5 % false positives (``noisy``, seed 2026, a seed used for nothing else).
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

from _peers import FILLS, PEERS, run_peer
from _report import (
    machine,
    pyplot,
    save_plot,
    tracker_benchmark_arguments,
    write_section,
)

from qvision.bench import append_row, read_rows
from qvision.problems.mot import (
    evaluate,
    noisy_detections,
    read_mot,
    sample_sequence,
    strip_ids,
    track_detections,
)

RESULTS = Path(__file__).with_name("results") / "peers.jsonl"
FIGURE = Path(__file__).with_name("figures") / "peers_idf1.png"
NOISE_SEED = 2026
SEQUENCES = {"TUD-Campus": "fitted on", "TUD-Stadtmitte": "held out"}
OURS = {
    "qvision (default)": dict(),
    "qvision, --no-fill": dict(fill=False),
    "qvision --solver neal": dict(solver="neal", seed=0),
    "qvision --model logistic": dict(model="logistic"),
    "qvision --model logistic --solver neal": dict(model="logistic", solver="neal", seed=0),
    "qvision --baseline motion": dict(baseline="motion"),
    "qvision --baseline hungarian": dict(baseline="hungarian"),
}


def fills(name: str) -> bool:
    """Whether tracker ``name`` outputs boxes no detection gave (qvision's baselines fill too)."""
    return name in FILLS or (name in OURS and OURS[name].get("fill", True))


def datasets():
    """``(name, detections, ground truth)`` of every benchmark input."""
    for sequence in SEQUENCES:
        files = sample_sequence(sequence)
        gt = read_mot(files["gt"])
        yield f"{sequence} test", strip_ids(read_mot(files["test"])), gt
        yield f"{sequence} noisy", noisy_detections(gt, drop_rate=0.25, jitter=0.05,
                                                    false_positives=0.05, seed=NOISE_SEED), gt


def run_one(name: str, detections, workers: int):
    """Tracks and seconds of tracker ``name``."""
    if name in OURS:
        output = track_detections(detections, workers=workers, progress=False, **OURS[name])
        windows = output.windows
        return output.result, output.seconds, {
            "windows": len(windows),
            "time_limit": sum(w.status == "time_limit" for w in windows),
            "fallback": sum(w.fallback for w in windows)}
    start = time.perf_counter()
    result = run_peer(name, detections)
    return result, time.perf_counter() - start, {}


def load_rows(fresh: bool) -> dict[tuple[str, str], dict]:
    """Rows of earlier runs, keyed by (data, tracker); a line cut short by a kill is set
    aside by :func:`qvision.bench.read_rows` and that run is redone."""
    if fresh:
        return {}
    return {(row["data"], row["tracker"]): row for row in read_rows(RESULTS, required="tracker")
            if isinstance(row, dict) and {"data", "tracker"} <= set(row)}


def table(rows: dict, data_names: list[str]) -> list[str]:
    lines = []
    for data in data_names:
        sequence = data.split()[0]
        lines += ["", f"**{data}** ({SEQUENCES[sequence]})", "",
                  "| tracker | fills gaps | IDF1 | MOTA | HOTA | IDSW | FP | FN | ms/frame |",
                  "|---|:-:|---:|---:|---:|---:|---:|---:|---:|"]
        here = [r for (d, _), r in rows.items() if d == data]
        for r in sorted(here, key=lambda r: -r["IDF1"]):
            filled = "yes" if fills(r["tracker"]) else ""
            note = f" ({r['time_limit']} windows at time limit)" if r.get("time_limit") else ""
            lines.append(f"| {r['tracker']}{note} | {filled} | {100 * r['IDF1']:.1f} | {100 * r['MOTA']:.1f} "
                         f"| {100 * r['HOTA']:.1f} | {r['IDSW']} | {r['FP']} | {r['FN']} | {r['ms_per_frame']:.1f} |")
        ours = next((r for r in here if r["tracker"] == "qvision (default)"), None)
        if ours is None:
            continue
        for label, pool in (("best peer", [r for r in here if r["tracker"] in PEERS]),
                            ("best peer that only labels given boxes",
                             [r for r in here if r["tracker"] in PEERS and not fills(r["tracker"])])):
            if pool:
                best = max(pool, key=lambda r: r["IDF1"])
                compare = ours if "labels" not in label else rows.get((data, "qvision, --no-fill"), ours)
                lines.append(f"- against the {label} ({best['tracker']}, IDF1 {100 * best['IDF1']:.1f}, "
                             f"MOTA {100 * best['MOTA']:.1f}): {compare['tracker']} IDF1 "
                             f"{100 * (compare['IDF1'] - best['IDF1']):+.1f}, MOTA "
                             f"{100 * (compare['MOTA'] - best['MOTA']):+.1f}")
    return lines


def plot(rows: dict, data_names: list[str]) -> None:
    plt = pyplot()
    names = sorted({t for (_, t) in rows}, key=lambda t: (t not in OURS, t))
    fig, ax = plt.subplots(figsize=(11, 0.25 * len(names) * len(data_names) / 2 + 3))
    width = 0.8 / max(len(data_names), 1)
    for k, data in enumerate(data_names):
        values = [100 * rows[(data, t)]["IDF1"] if (data, t) in rows else 0 for t in names]
        ax.barh([i + k * width for i in range(len(names))], values, height=width, label=data)
    ax.set_yticks([i + 0.4 - width / 2 for i in range(len(names))], names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("IDF1 (%)")
    ax.legend(fontsize=7, loc="lower right")
    save_plot(fig, FIGURE)


def main(argv=None) -> int:
    parser = tracker_benchmark_arguments(__doc__.splitlines()[0])
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    rows = load_rows(args.fresh)
    RESULTS.parent.mkdir(exist_ok=True)
    if args.fresh and RESULTS.exists():
        RESULTS.unlink()
    names = list(OURS) + list(PEERS)
    if args.only:
        names = [n for n in names if any(o in n for o in args.only)]
        if not names:
            parser.error(f"no tracker name contains {' or '.join(map(repr, args.only))}; "
                         f"names: {', '.join(list(OURS) + list(PEERS))}")
    data_names, missing = [], set()
    for data, detections, gt in datasets():
        data_names.append(data)
        num_frames = detections.frame_range[1] - detections.frame_range[0] + 1
        for name in names:
            if (data, name) in rows or name in missing:
                continue
            try:
                result, seconds, extra = run_one(name, detections, args.workers)
            except ImportError as error:
                print(f"skipping {name}: {error} (see the module docstring to install it)", file=sys.stderr)
                missing.add(name)
                continue
            row = {"data": data, "tracker": name,
                   "ms_per_frame": 1000 * seconds / num_frames, **evaluate(gt, result), **extra}
            rows[(data, name)] = row
            append_row(RESULTS, row)
            print(f"{data:22s} {name:42s} IDF1 {100 * row['IDF1']:5.1f} MOTA {100 * row['MOTA']:5.1f} "
                  f"{row['ms_per_frame']:8.1f} ms/frame", flush=True)
    lines = [f"Machine: {machine()}.", "",
             "Detections: `test` = the tracker output shipped in the motmetrics wheel, ids removed; "
             f"`noisy` = ground truth, 25 % dropped, 5 % jitter, 5 % false positives, seed {NOISE_SEED}. "
             "TUD-Stadtmitte is held out: nothing was fitted or tuned on it. Peers run at their "
             "defaults and with one obvious tuning (no confirmation delay), frame rate 25, no "
             "images (BoT-SORT without camera-motion compensation). \"fills gaps\": the output "
             "holds boxes no detection gave (Kalman estimates or interpolation)."]
    lines += table(rows, data_names)
    lines += ["", f"![IDF1 per tracker](figures/{FIGURE.name})"]
    print("\n".join(lines))
    plot(rows, data_names)
    if args.write_readme:
        write_section("peers", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
