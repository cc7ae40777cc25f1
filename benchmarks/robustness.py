"""qvision track and its peers on every cell of the detection-condition matrix, and held out.

Run: ``python benchmarks/robustness.py --write-readme`` (peers as in ``peers.py``; about
15 minutes on two cores). Rows go to ``benchmarks/results/robustness.jsonl`` one at a time;
a rerun skips rows already there (``--fresh`` starts over), so a killed run resumes.

Development inputs (what models and defaults were chosen on): every cell of
:data:`~qvision.problems.mot.conditions.DEVELOPMENT_MATRIX` applied to TUD-Campus ground
truth and five clean walker sequences (seeds 7000 + 10·cell + source; the fourth a two-way
pavement, the fifth people walking in groups, added after the models were trained), plus TUD-Campus's
shipped tracker output. Held out (reported, never tuned on): TUD-Stadtmitte's tracker
output and Stadtmitte ground truth under four matrix cells with seeds 9000 + cell. (Its
failures were diagnosed once, which is where the edge and crossing rules of re-identification
came from; their thresholds were not chosen on it.) The four noisy cells are also drawn five
more times (seeds 20000 + 100·draw + cell), reported per cell as the mean and worst margin,
so that one draw's luck shows; nothing is chosen on them either.
A cell's figure is the mean over its sources; the table sets qvision's default against the
best peer of that cell, and the summary gives the mean and the worst cell.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np
from _peers import PEERS, run_peer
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

RESULTS = Path(__file__).with_name("results") / "robustness.jsonl"
FIGURE = Path(__file__).with_name("figures") / "robustness_idf1.png"
TRACKER_OUTPUT = "tracker output"
HELD_OUT_CELLS = ("base", "miss 40%", "misses 35%, constant, FP near", "everything")
HELD_OUT_DRAWS = 5  # more draws of each held-out detector, so one unlucky draw shows as one
BLENDED = "qvision --motion-weight 0.3"  # the crowds benchmark runs it beside the default
OURS = {"qvision (default)": {}, "qvision --solver neal": {"solver": "neal", "seed": 0},
        BLENDED: {"motion_weight": 0.3}}
MATRIX_RUNS = ("qvision (default)", "qvision --solver neal")  # the matrix's runs of ours


def development_inputs():
    """``(cell, source, detections, ground truth)`` of the development matrix."""
    sources = development_sources()
    for c, (cell, conditions) in enumerate(DEVELOPMENT_MATRIX.items()):
        for s, (source, gt) in enumerate(sources.items()):
            yield cell, source, degrade(gt, conditions, seed=7000 + 10 * c + s), gt
    campus = sample_sequence("TUD-Campus")
    yield TRACKER_OUTPUT, "TUD-Campus", strip_ids(read_mot(campus["test"])), read_mot(campus["gt"])


def held_out_inputs():
    """The same kinds of input on TUD-Stadtmitte, which nothing was fitted on."""
    files = sample_sequence("TUD-Stadtmitte")
    gt = read_mot(files["gt"])
    yield TRACKER_OUTPUT, "TUD-Stadtmitte", strip_ids(read_mot(files["test"])), gt
    names = list(DEVELOPMENT_MATRIX)
    for cell in HELD_OUT_CELLS:
        yield cell, "TUD-Stadtmitte", degrade(gt, DEVELOPMENT_MATRIX[cell], seed=9000 + names.index(cell)), gt


def held_out_draws(draws: int = HELD_OUT_DRAWS):
    """Each held-out detector cell ``draws`` more times on TUD-Stadtmitte (seeds 20000 +
    100·draw + cell, used for nothing else): how far one draw's margin is from the usual."""
    gt = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    names = list(DEVELOPMENT_MATRIX)
    for draw in range(1, draws + 1):
        for cell in HELD_OUT_CELLS:
            seed = 20000 + 100 * draw + names.index(cell)
            yield cell, f"TUD-Stadtmitte draw {draw}", degrade(gt, DEVELOPMENT_MATRIX[cell], seed=seed), gt


def draw_table(rows: list[dict], split: str, ours: str = "qvision (default)") -> list[str]:
    """Per cell: qvision's margin over each draw's best peer, its mean and worst, and how
    many draws fall short of the issue's bar (1 IDF1 behind the best peer)."""
    idf1: dict[str, list[tuple[float, float]]] = {}  # (ours, the best peer's) per draw
    for (_, cell), (mine, _, best) in against_best_peer(rows, split, ours).items():
        idf1.setdefault(cell, []).append((100 * mine["IDF1"], 100 * best["IDF1"]))
    lines = ["| cell | draws | qvision IDF1, mean | best peer's, mean | ΔIDF1 mean | worst | draws behind by > 1 |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for cell, pairs in idf1.items():
        pairs = np.array(pairs)
        d = pairs[:, 0] - pairs[:, 1]
        lines.append(f"| {cell} | {len(d)} | {pairs[:, 0].mean():.1f} | {pairs[:, 1].mean():.1f} "
                     f"| {d.mean():+.1f} | {d.min():+.1f} | {(d < -1).sum()} |")
    return lines


def run_tracker(name: str, detections):
    """Tracks of ``name`` and its seconds."""
    warnings.filterwarnings("ignore")
    start = time.perf_counter()
    if name in OURS:
        result = track_detections(detections, workers=0, progress=False, **OURS[name]).result
    else:
        result = run_peer(name, detections)
    return result, time.perf_counter() - start


def _job(args):
    split, cell, source, name, detections, gt = args
    try:
        result, seconds = run_tracker(name, detections)
    except ImportError as error:
        return {"skip": f"{name}: {error}"}
    frames = detections.frame_range[1] - detections.frame_range[0] + 1
    return {"split": split, "cell": cell, "source": source, "tracker": name,
            "ms_per_frame": 1000 * seconds / frames, **evaluate(gt, result)}


def key(row: dict) -> tuple:
    return row["split"], row["cell"], row["source"], row["tracker"]


def cell_means(rows: list[dict], split: str) -> dict[tuple[str, str], dict]:
    """Mean metrics per (cell, tracker) over the cell's sources."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        if row["split"] == split:
            groups.setdefault((row["cell"], row["tracker"]), []).append(row)
    return {k: {m: float(np.mean([r[m] for r in v])) for m in ("IDF1", "MOTA", "IDSW", "ms_per_frame")}
            | {"sources": len(v)} for k, v in groups.items()}


def table(rows: list[dict], split: str, ours: str = "qvision (default)") -> tuple[list[str], list[float]]:
    means = cell_means(rows, split)
    cells = list(dict.fromkeys(cell for cell, _ in means))
    lines = ["| cell | qvision IDF1 / MOTA / IDSW | neal IDF1 | best peer | its IDF1 / MOTA / IDSW | ΔIDF1 | ΔMOTA |",
             "|---|---:|---:|---|---:|---:|---:|"]
    deltas = []
    for cell in cells:
        mine = means.get((cell, ours))
        peers = {t: m for (c, t), m in means.items() if c == cell and t in PEERS}
        if mine is None or not peers:
            continue
        best_name, best = max(peers.items(), key=lambda item: item[1]["IDF1"])
        neal = means.get((cell, "qvision --solver neal"))
        neal_idf1 = "" if neal is None else f"{100 * neal['IDF1']:.1f}"
        deltas.append(100 * (mine["IDF1"] - best["IDF1"]))
        lines.append(f"| {cell} | {100 * mine['IDF1']:.1f} / {100 * mine['MOTA']:.1f} / {mine['IDSW']:.1f} "
                     f"| {neal_idf1} | {best_name} "
                     f"| {100 * best['IDF1']:.1f} / {100 * best['MOTA']:.1f} / {best['IDSW']:.1f} "
                     f"| {deltas[-1]:+.1f} | {100 * (mine['MOTA'] - best['MOTA']):+.1f} |")
    return lines, deltas


def against_best_peer(rows: list[dict], split: str, ours: str = "qvision (default)"):
    """``{(source, cell): (our row, best peer's name, its row)}`` for every input of
    ``split`` that ``ours`` and at least one peer ran on (best: highest IDF1)."""
    runs: dict[tuple[str, str], dict[str, dict]] = {}
    for row in rows:
        if row["split"] == split:
            runs.setdefault((row["source"], row["cell"]), {})[row["tracker"]] = row
    out = {}
    for k, by_tracker in runs.items():
        peers = {t: r for t, r in by_tracker.items() if t in PEERS}
        if ours in by_tracker and peers:
            name, best = max(peers.items(), key=lambda item: item[1]["IDF1"])
            out[k] = (by_tracker[ours], name, best)
    return out


def by_source(rows: list[dict], split: str, ours: str = "qvision (default)") -> list[str]:
    """Per source: qvision's IDF1 margin over the best peer of each cell on that source,
    mean and worst, so a source the cell means hide shows."""
    deltas: dict[str, dict[str, float]] = {}
    for (source, cell), (mine, _, best) in against_best_peer(rows, split, ours).items():
        deltas.setdefault(source, {})[cell] = 100 * (mine["IDF1"] - best["IDF1"])
    lines = ["| source | cells | mean ΔIDF1 | worst ΔIDF1 (cell) |", "|---|---:|---:|---|"]
    for source, cells in deltas.items():
        worst = min(cells, key=cells.get)
        lines.append(f"| {source} | {len(cells)} | {np.mean(list(cells.values())):+.1f} "
                     f"| {cells[worst]:+.1f} ({worst}) |")
    return lines


def plot(rows: list[dict]) -> None:
    plt = pyplot()
    means = cell_means(rows, "development")
    cells = list(dict.fromkeys(cell for cell, _ in means))
    ours = [100 * means.get((c, "qvision (default)"), {"IDF1": 0})["IDF1"] for c in cells]
    best = [100 * max((m["IDF1"] for (cc, t), m in means.items() if cc == c and t in PEERS), default=0)
            for c in cells]
    fig, ax = plt.subplots(figsize=(9, 0.3 * len(cells) + 1.5))
    y = np.arange(len(cells))
    ax.barh(y - 0.2, ours, height=0.4, label="qvision (default)")
    ax.barh(y + 0.2, best, height=0.4, label="best peer of the cell")
    ax.set_yticks(y, cells, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("IDF1 (%), mean over the cell's sources")
    ax.legend(fontsize=7)
    save_plot(fig, FIGURE)


def run_all(args, parser, results: Path, split_inputs, trackers, desc: str) -> list[dict]:
    """Every row of ``results`` after running the (split, input, tracker) jobs not there yet,
    one row appended at a time (a killed run resumes): ``split_inputs`` gives ``(split,
    inputs)`` pairs, ``trackers`` the names ``--only`` filters."""
    results.parent.mkdir(exist_ok=True)
    if args.fresh and results.exists():
        results.unlink()
    rows = read_rows(results, required="tracker")
    done = {key(r) for r in rows}
    names = [n for n in trackers if not args.only or any(o in n for o in args.only)]
    if not names:
        parser.error(f"no tracker name contains {' or '.join(map(repr, args.only))}")
    every = [(split, cell, source, name, dets, gt) for split, inputs in split_inputs
             for cell, source, dets, gt in inputs for name in names]
    jobs = [job for job in every if job[:4] not in done]
    from tqdm import tqdm

    from qvision.cli import EXIT_INTERRUPTED
    from qvision.executors import executor

    skipped = set()
    try:
        with executor(args.workers if jobs else 0, jobs=len(jobs)) as pool:
            for _, row in tqdm(pool.map_unordered(_job, jobs), total=len(jobs), desc=desc, unit="run", mininterval=5):
                if isinstance(row, BaseException):
                    raise row
                if "skip" in row:
                    skipped.add(row["skip"])
                    continue
                rows.append(row)
                append_row(results, row)
    except KeyboardInterrupt:
        print(f"interrupted; the rows recorded so far are in {results}, "
              "and the same command resumes from them", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None
    for line in sorted(skipped):
        print(f"skipped {line}", file=sys.stderr)
    # rows in the inputs' order (they finish in any), so the tables keep theirs
    position = {job[:4]: k for k, job in enumerate(every)}
    return sorted(rows, key=lambda row: position.get(key(row), len(position)))


def main(argv=None) -> int:
    parser = tracker_benchmark_arguments(__doc__.splitlines()[0])
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    rows = run_all(args, parser, RESULTS, (("development", development_inputs()), ("held out", held_out_inputs()),
                                           ("held out draws", held_out_draws())),
                   list(MATRIX_RUNS) + list(PEERS), "robustness")
    lines = [f"Machine: {machine()}.", "",
             "Each cell: the mean over its sources (TUD-Campus ground truth and five walker sequences, one a two-way pavement, one of people walking in groups, "
             "under the cell's detector; TUD-Campus's shipped tracker output for \"tracker output\"). "
             "Peers as in the peer table, at defaults, one obvious tuning, and their own examples' "
             "settings; \"best peer\" is the best of them in that cell.", "",
             "**Development matrix** (what the similarity and the defaults were chosen on)", ""]
    body, deltas = table(rows, "development")
    lines += body
    if deltas:
        lines += ["", f"qvision − best peer, IDF1: mean {np.mean(deltas):+.1f}, worst cell {min(deltas):+.1f}."]
        lines += ["", "By source (qvision − the best peer of each cell on that source):", ""]
        lines += by_source(rows, "development")
    lines += ["", "**Held out: TUD-Stadtmitte** (never trained or tuned on; the noisy rows use the "
              "matrix's own detector models with seeds used for nothing else)", ""]
    held, held_deltas = table(rows, "held out")
    lines += held
    if held_deltas:
        lines += ["", f"qvision − best peer, IDF1: mean {np.mean(held_deltas):+.1f}, worst {min(held_deltas):+.1f}."]
    drawn = draw_table(rows, "held out draws")
    if len(drawn) > 2:
        lines += ["", f"**Held out, {HELD_OUT_DRAWS} more draws of each detector** (TUD-Stadtmitte, seeds 20000 + "
                  "100·draw + cell; the table above is the first draw, the one issue 24's check reads)", "", *drawn]
    lines += ["", f"![IDF1 per cell](figures/{FIGURE.name})"]
    print("\n".join(lines))
    plot(rows)
    if args.write_readme:
        write_section("robustness", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
