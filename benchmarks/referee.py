"""Referee signals (thesis ch. 3): Table 3.1 in form, the new-signal experiment, and the
fusion of several robots against the best single robot and a vote.

Run: ``python benchmarks/referee.py --write-readme`` (about 12 minutes on 2 cores). Each
finished training or evaluation is one line of ``benchmarks/results/referee.jsonl`` and a
rerun resumes (``--fresh`` starts over).

Held out, used for nothing else: ``real`` samples of generator seeds 5000-5002 (people
and a detector never seen in training), streams 9000-9199 (5 robots), 9200-9479 (1-7
robots, 40 each) and 9500-9539 (5 robots under two conditions the models were not fitted
on). Training data: generator seed 2, 6 repeats (the shipped recogniser used seed 1 and
24 repeats; Table 3.1's recognisers here are trained afresh per domain mix), validation
on other performers. The fusion model is the shipped one (``data/fusion.json``: fitted on
development streams 200-259 with the shipped recogniser).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _report import machine, pyplot, save_plot, write_section

from qvision.bench.runner import append_row, read_rows

RESULTS = Path(__file__).with_name("results") / "referee.jsonl"
FIGURES = Path(__file__).with_name("figures")
REAL_SEEDS = (5000, 5001, 5002)
FUSION_STREAMS = range(9000, 9200)
ROBOT_STREAMS = {r: range(9200 + 40 * (r - 1), 9200 + 40 * r) for r in range(1, 8)}
CONDITION_STREAMS = range(9500, 9540)
TRAIN_SEED = 2
# Table 3.1's rows: which domains the recogniser is trained on ("synthetic easy" keeps the
# synthetic domain's easy views only).
MIXES = [("SYN easy",), ("SYN easy", "SYN hard"), ("CK front",), ("CK game",), ("CK front", "CK game"),
         ("SYN easy", "CK front"), ("SYN easy", "CK game"), ("SYN easy", "CK front", "CK game"),
         ("SYN easy", "SYN hard", "CK front"), ("SYN easy", "SYN hard", "CK game"),
         ("SYN easy", "SYN hard", "CK front", "CK game")]
THESIS = {  # Table 3.1: test full, easy, hard, gesture, direction
    ("SYN easy",): (27.9, 33.3, 16.1, 32.4, 50.9), ("SYN easy", "SYN hard"): (21.9, 25.2, 14.6, 26.6, 57.5),
    ("CK front",): (30.8, 28.0, 37.1, 33.8, 42.8), ("CK game",): (60.4, 65.0, 50.2, 62.6, 77.3),
    ("CK front", "CK game"): (69.3, 74.3, 58.4, 70.5, 80.8), ("SYN easy", "CK front"): (52.8, 54.7, 48.7, 55.5, 70.5),
    ("SYN easy", "CK game"): (74.4, 82.5, 56.6, 74.7, 83.3),
    ("SYN easy", "CK front", "CK game"): (76.1, 85.6, 55.4, 76.1, 83.5),
    ("SYN easy", "SYN hard", "CK front"): (46.8, 52.5, 34.5, 48.2, 60.6),
    ("SYN easy", "SYN hard", "CK game"): (72.5, 81.3, 53.2, 73.1, 82.9),
    ("SYN easy", "SYN hard", "CK front", "CK game"): (73.3, 79.4, 59.9, 74.0, 84.7),
}
DOMAIN_OF = {"SYN easy": "synthetic", "SYN hard": "synthetic", "CK front": "studio", "CK game": "game"}


def _mix_data(mix, cache):
    from qvision.problems.referee.generator import RefereeSamples, generate_domain

    parts = []
    for name in mix:
        domain = DOMAIN_OF[name]
        if domain not in cache:
            cache[domain] = generate_domain(domain, seed=TRAIN_SEED, repeats=6)
        data = cache[domain]
        if domain == "synthetic":
            data = data.subset(data.hard if name == "SYN hard" else ~data.hard)
        parts.append(data)
    data = RefereeSamples.concatenate(parts)
    held = {p for part in parts for p in sorted(set(part.performer.tolist()))[-2:]}
    validation = np.isin(data.performer, sorted(held))
    return data.subset(~validation), data.subset(validation)


def table_row(mix, cache, real) -> dict:
    from qvision.problems.referee.recogniser import accuracy_report, train

    training, validation = _mix_data(mix, cache)
    recogniser = train(training, validation)
    probabilities = recogniser.predict_samples(real.keypoints)
    row = {"part": "table", "mix": list(mix), "train_samples": len(training)}
    for name, mask in (("full", slice(None)), ("easy", ~real.hard), ("hard", real.hard)):
        report = accuracy_report(probabilities[mask], real.label[mask])
        row[name] = report["accuracy"]
        if name == "full":
            row["gesture"], row["direction"] = report["gesture"], report["direction"]
    predicted = probabilities.argmax(axis=1)
    row["per_class_easy"] = [float((predicted[(real.label == c) & ~real.hard] == c).mean())
                             for c in range(probabilities.shape[1])]
    row["confusion"] = np.bincount(real.label * probabilities.shape[1] + predicted,
                                   minlength=probabilities.shape[1] ** 2).tolist()
    return row


def shipped_row(recogniser, real) -> dict:
    from qvision.problems.referee.recogniser import accuracy_report

    probabilities = recogniser.predict_samples(real.keypoints)
    return {"part": "shipped", **{name: accuracy_report(probabilities[mask], real.label[mask])["accuracy"]
                                  for name, mask in (("full", slice(None)), ("easy", ~real.hard), ("hard", real.hard))}}


def _conditions():
    from qvision.problems.referee.views import DetectorSettings

    # Off-development checks: each changes one thing the fusion model was not fitted on.
    return {"detector 2.5x": {"detector": DetectorSettings().harsher(2.5)}, "style spread 2.0": {"spread": 2.0}}


def fusion_row(seed: int, robots: int, recogniser, reliability, settings, temperature, condition=None) -> dict:
    import qvision
    from qvision.problems.referee.fusion import (
        RefereeFusion,
        announce,
        signal_accuracy,
        signal_decisions,
        signal_segments,
        vote_accuracy,
        voted_accuracy,
    )
    from qvision.problems.referee.streams import generate_stream, observe, step_truth

    stream = generate_stream(seed, robots=robots, seconds=60, **(_conditions()[condition] if condition else {}))
    evidence = observe(stream, recogniser)
    truth = step_truth(stream.labels)
    problem = RefereeFusion(evidence.probabilities, reliability.weights(evidence.viewpoints), settings)
    start = time.perf_counter()
    fused = qvision.solve(problem, solver="viterbi").best.labels
    decode_ms = (time.perf_counter() - start) * 1000
    classes = np.array([c for *_, c in signal_segments(truth)])
    single = [signal_accuracy(p.argmax(axis=1), truth) for p in evidence.probabilities]
    # Each robot alone through the same chain (its own reliability, the same stream model)
    alone = [qvision.solve(problem.alone(r), solver="viterbi").best.labels for r in range(robots)]
    decided = np.stack([signal_decisions(labels, truth) for labels in alone])
    marginals = problem.class_marginals(temperature)
    decisions = announce(marginals, 0.9)
    latencies, right = [], 0
    for a, b, c in signal_segments(truth):
        said = [(t, k) for t, k in decisions if a <= t < b + 2]
        if said:
            latencies.append(said[0][0] - a)
            right += int(said[0][1] == c)
    confidence, predicted = marginals.max(axis=1), marginals.argmax(axis=1)
    return {"part": "fusion", "condition": condition, "seed": seed, "robots": robots,
            "fused": signal_accuracy(fused, truth), "fused_steps": float((fused == truth).mean()),
            "best_single": max(single), "mean_single": float(np.mean(single)),
            "voted": voted_accuracy(evidence.probabilities, truth),
            "best_chain": float((decided == classes).mean(axis=1).max()),
            "mean_chain": float((decided == classes).mean()), "voted_chain": vote_accuracy(alone, truth),
            "any_chain": float((decided == classes).any(axis=0).mean()),
            "decode_ms": decode_ms, "signals": len(classes),
            "announced": len(latencies), "announced_right": right, "latency_steps": latencies,
            "confidence": confidence.round(4).tolist(), "correct": (predicted == truth).astype(int).tolist(),
            "viewpoints": evidence.viewpoints.round(3).tolist(), "weights": problem.weights.round(3).tolist()}


def speed_row(recogniser, reliability, settings) -> dict:
    import torch

    import qvision
    from qvision.problems.referee.fusion import RefereeFusion
    from qvision.problems.referee.recogniser import windows
    from qvision.problems.referee.streams import generate_stream, observe

    torch.set_num_threads(1)
    stream = generate_stream(1, robots=5, seconds=60)
    one = windows(stream.keypoints[:1, :15], 0)
    recogniser.probabilities(one)
    start = time.perf_counter()
    for _ in range(200):
        recogniser.probabilities(one)
    window_ms = (time.perf_counter() - start) / 200 * 1000
    evidence = observe(stream, recogniser)
    problem = RefereeFusion(evidence.probabilities, reliability.weights(evidence.viewpoints), settings)
    times = []
    for _ in range(5):
        start = time.perf_counter()
        qvision.solve(problem, solver="viterbi")
        times.append((time.perf_counter() - start) * 1000)
    return {"part": "speed", "window_ms": window_ms, "fusion_ms": float(np.median(times))}


def _key(row):
    return (row["part"], tuple(row.get("mix", ())), row.get("seed"), row.get("robots"), row.get("condition"))


def run(args) -> list[dict]:
    from tqdm import tqdm

    from qvision.problems.referee.fusion import shipped_fusion
    from qvision.problems.referee.generator import RefereeSamples, generate_domain
    from qvision.problems.referee.recogniser import shipped_recogniser

    RESULTS.parent.mkdir(exist_ok=True)
    if args.fresh and RESULTS.exists():
        RESULTS.unlink()
    rows = read_rows(RESULTS, required="part")
    done = {_key(r) for r in rows}
    real = RefereeSamples.concatenate([generate_domain("real", seed=s, repeats=1) for s in REAL_SEEDS])
    cache: dict = {}
    for mix in tqdm([m for m in MIXES if ("table", m, None, None, None) not in done], desc="Table 3.1", unit="mix"):
        row = table_row(mix, cache, real)
        rows.append(row)
        append_row(RESULTS, row)
    recogniser = shipped_recogniser()
    reliability, settings, temperature = shipped_fusion()
    if ("shipped", (), None, None, None) not in done:
        row = shipped_row(recogniser, real)
        rows.append(row)
        append_row(RESULTS, row)
    jobs = [(s, 5, None) for s in FUSION_STREAMS] + [(s, r, None) for r, seeds in ROBOT_STREAMS.items() for s in seeds]
    jobs += [(s, 5, c) for c in _conditions() for s in CONDITION_STREAMS]
    for seed, robots, condition in tqdm([j for j in jobs if ("fusion", (), *j) not in done], desc="fusion",
                                        unit="stream"):
        row = fusion_row(seed, robots, recogniser, reliability, settings, temperature, condition)
        rows.append(row)
        append_row(RESULTS, row)
    if ("speed", (), None, None, None) not in done:
        row = speed_row(recogniser, reliability, settings)
        rows.append(row)
        append_row(RESULTS, row)
    return rows


def _ece(confidence: np.ndarray, correct: np.ndarray, bins: int = 10) -> float:
    which = np.minimum((confidence * bins).astype(int), bins - 1)
    return float(sum(abs(correct[which == b].mean() - confidence[which == b].mean()) * (which == b).mean()
                     for b in range(bins) if (which == b).any()))


def report(rows: list[dict]) -> str:
    from qvision.problems.referee.signals import NUM_CLASSES, SIGNALS

    table = {tuple(r["mix"]): r for r in rows if r["part"] == "table"}
    lines = [f"Machine: {machine()}.", "",
             f"**Table 3.1 in form**: a recogniser trained per domain mix (generator seed {TRAIN_SEED}, "
             f"6 repeats), tested on `real` samples of seeds {REAL_SEEDS[0]}-{REAL_SEEDS[-1]} "
             "(people and a detector never seen in training). Ours beside the thesis' (images, not keypoints).", "",
             "| SYN easy | SYN hard | CK front | CK game | full | easy | hard | gesture | direction | thesis full / easy / hard |",
             "|:-:|:-:|:-:|:-:|---:|---:|---:|---:|---:|---|"]
    for mix in MIXES:
        if mix not in table:
            continue
        r, t = table[mix], THESIS[mix]
        ticks = " | ".join("✓" if name in mix else "" for name in ("SYN easy", "SYN hard", "CK front", "CK game"))
        lines.append(f"| {ticks} | {100 * r['full']:.1f} | {100 * r['easy']:.1f} | {100 * r['hard']:.1f} | "
                     f"{100 * r['gesture']:.1f} | {100 * r['direction']:.1f} | {t[0]} / {t[1]} / {t[2]} |")
    if table:
        best = max(table, key=lambda m: table[m]["full"])
        lines += ["", f"Best mix on the full test set: {' + '.join(best)} ({100 * table[best]['full']:.1f} %)."]
        combos = [m for m in table if len(m) > 1]
        singles = [m for m in table if len(m) == 1]
        if combos and singles:
            lines.append(f"Best combination {100 * max(table[m]['full'] for m in combos):.1f} % against the best "
                         f"single domain {100 * max(table[m]['full'] for m in singles):.1f} % (the thesis: 76.1 against 60.4).")
        if ("CK front",) in table and ("SYN easy", "CK front") in table:
            lines.append("**A new signal from synthetic data only** (class 12 is absent from CK front): class 12 "
                         f"on easy real views {100 * table[('CK front',)]['per_class_easy'][12]:.0f} % trained on CK "
                         f"front alone, {100 * table[('SYN easy', 'CK front')]['per_class_easy'][12]:.0f} % with SYN easy added.")
        full_mix = ("SYN easy", "CK front", "CK game")
        if full_mix in table:
            per = table[full_mix]["per_class_easy"]
            lines += ["", "Per class on easy real views (SYN easy + CK front + CK game): " +
                      ", ".join(f"{SIGNALS[c].name} {100 * per[c]:.0f}" for c in range(NUM_CLASSES)) + "."]
    shipped = [r for r in rows if r["part"] == "shipped"]
    if shipped:
        r = shipped[-1]
        lines += ["", f"The shipped recogniser (the same mix, generator seed 1, 24 repeats) on the same `real` "
                  f"samples: full {100 * r['full']:.1f} %, easy {100 * r['easy']:.1f} %, hard {100 * r['hard']:.1f} %."]
    fusion = [r for r in rows if r["part"] == "fusion" and r["seed"] in FUSION_STREAMS and not r.get("condition")]
    keys = ("fused", "best_chain", "mean_chain", "voted_chain", "best_single", "mean_single", "voted", "any_chain")
    if fusion and all("best_chain" in r for r in fusion):
        f = {k: np.mean([r[k] for r in fusion]) for k in keys + ("fused_steps",)}
        worst = {k: min(r["fused"] - r[k] for r in fusion) for k in ("best_chain", "best_single")}
        conf = np.concatenate([r["confidence"] for r in fusion])
        correct = np.concatenate([r["correct"] for r in fusion])
        lat = np.concatenate([r["latency_steps"] for r in fusion if r["latency_steps"]]) if any(
            r["latency_steps"] for r in fusion) else np.zeros(0)
        lines += ["", f"**Fusion** on {len(fusion)} held-out streams (seeds {FUSION_STREAMS.start}-"
                  f"{FUSION_STREAMS.stop - 1}, 5 robots at random places, 60 s, the `real` domain's people and "
                  "detector), shipped recogniser and fusion model: share of signals right. A robot alone "
                  "is decided two ways: by the same chain on its evidence only, and by its recogniser's "
                  "argmax per window (the most frequent class over the signal's steps).", "",
                  "| decision | signals right | fused minus it: mean / worst stream |", "|---|---:|---:|",
                  f"| fused (chain, viterbi) | {100 * f['fused']:.1f} % ({100 * f['fused_steps']:.1f} % of steps) | |"]
        for key, name in (("best_chain", "best single robot in hindsight, its own chain"),
                          ("mean_chain", "a robot on average, its own chain"),
                          ("voted_chain", "vote of the robots' chains"),
                          ("best_single", "best single robot in hindsight, argmax"),
                          ("mean_single", "a robot on average, argmax"), ("voted", "vote of the robots, argmax")):
            tail = f"{100 * (f['fused'] - f[key]):+.1f} / {100 * worst[key]:+.1f}" if key in worst else \
                f"{100 * (f['fused'] - f[key]):+.1f}"
            lines.append(f"| {name} | {100 * f[key]:.1f} % | {tail} |")
        lines += ["", f"Signals that at least one robot's own chain gets right: {100 * f['any_chain']:.1f} %. "
                  f"Posteriors at the fitted temperature: expected calibration error {_ece(conf, correct):.3f} "
                  f"per step. Announced at posterior 0.9: {sum(r['announced'] for r in fusion)} of "
                  f"{sum(r['signals'] for r in fusion)} signals, {sum(r['announced_right'] for r in fusion)} right, "
                  f"median latency {np.median(lat) / 3 if len(lat) else float('nan'):.2f} s after the signal starts."]
    conditions = {}
    for r in rows:
        if r["part"] == "fusion" and r.get("condition"):
            conditions.setdefault(r["condition"], []).append(r)
    if conditions:
        lines += ["", f"**Off the development conditions** (streams {CONDITION_STREAMS.start}-"
                  f"{CONDITION_STREAMS.stop - 1}, 5 robots; the models unchanged): each row changes one thing.", "",
                  "| condition | fused | best single (chain) | best single (argmax) | vote (chain) | "
                  "fused minus best chain: mean / worst |", "|---|---:|---:|---:|---:|---:|"]
        for name, rs in conditions.items():
            m = {k: 100 * np.mean([r[k] for r in rs]) for k in keys}
            worst = 100 * min(r["fused"] - r["best_chain"] for r in rs)
            lines.append(f"| {name} | {m['fused']:.1f} | {m['best_chain']:.1f} | {m['best_single']:.1f} | "
                         f"{m['voted_chain']:.1f} | {m['fused'] - m['best_chain']:+.1f} / {worst:+.1f} |")
    by_robots = {}
    for r in rows:
        if r["part"] == "fusion" and r["seed"] not in FUSION_STREAMS and not r.get("condition") and "best_chain" in r:
            by_robots.setdefault(r["robots"], []).append(r)
    if by_robots:
        lines += ["", "| robots | streams | fused | best single (chain) | a robot (chain) | vote (chain) | best single (argmax) |",
                  "|---:|---:|---:|---:|---:|---:|---:|"]
        for robots in sorted(by_robots):
            rs = by_robots[robots]
            m = {k: 100 * np.mean([r[k] for r in rs]) for k in keys}
            lines.append(f"| {robots} | {len(rs)} | {m['fused']:.1f} | {m['best_chain']:.1f} | {m['mean_chain']:.1f} | "
                         f"{m['voted_chain']:.1f} | {m['best_single']:.1f} |")
    speed = [r for r in rows if r["part"] == "speed"]
    if speed:
        lines += ["", f"**Speed** (one core): the recogniser {speed[-1]['window_ms']:.2f} ms per 15-frame window "
                  f"(target 4 ms); fusion of a 5-robot, 60-second stream by viterbi {speed[-1]['fusion_ms']:.1f} ms "
                  "(target 50 ms)."]
    _plots(table, fusion)
    if table or fusion:
        lines += ["", "![confusion](figures/referee_confusion.png) ![fusion](figures/referee_fusion.png)"]
    return "\n".join(lines)


def _plots(table, fusion) -> None:
    from qvision.problems.referee.signals import NUM_CLASSES, SIGNALS
    from qvision.problems.referee.views import FIELD, REFEREE

    plt = pyplot()
    full_mix = ("SYN easy", "CK front", "CK game")
    if full_mix in table:
        counts = np.array(table[full_mix]["confusion"]).reshape(NUM_CLASSES, NUM_CLASSES)
        share = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
        fig, ax = plt.subplots(figsize=(6.5, 5.5))
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(NUM_CLASSES), [s.name for s in SIGNALS], rotation=90, fontsize=7)
        ax.set_yticks(range(NUM_CLASSES), [s.name for s in SIGNALS], fontsize=7)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title("real test samples, SYN easy + CK front + CK game")
        save_plot(fig, FIGURES / "referee_confusion.png")
        plt.close(fig)
    if fusion:
        fig, (top, bars) = plt.subplots(1, 2, figsize=(11, 4.2))
        r = fusion[0]
        top.add_patch(plt.Rectangle((-FIELD[0] / 2, -FIELD[1] / 2), *FIELD, fill=False))
        top.plot(*REFEREE, "k^", markersize=10, label="referee")
        from qvision.problems.referee.streams import generate_stream

        cameras = generate_stream(r["seed"], robots=r["robots"], seconds=60).cameras
        for camera, w in zip(cameras, r["weights"]):
            top.scatter(camera.x, camera.y, s=60, c=[[1 - w, 0.2, w]])
            top.annotate(f"λ {w:.2f}", (camera.x, camera.y), textcoords="offset points", xytext=(5, 5), fontsize=8)
        top.set_aspect("equal")
        top.set_title(f"stream {r['seed']}: robots and their reliability")
        keys = ("fused", "best_chain", "mean_chain", "voted_chain", "best_single")
        bars.bar(range(5), [100 * np.mean([x[k] for x in fusion]) for k in keys], color="tab:blue")
        bars.set_xticks(range(5), ["fused", "best single\n(hindsight)", "a robot", "vote", "best single\nargmax"])
        bars.set_ylabel("signals right (%)")
        bars.set_title(f"{len(fusion)} held-out streams, 5 robots")
        save_plot(fig, FIGURES / "referee_fusion.png")
        plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--write-readme", action="store_true")
    parser.add_argument("--fresh", action="store_true", help="ignore earlier results")
    args = parser.parse_args()
    text = report(run(args))
    print(text)
    if args.write_readme:
        write_section("referee", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
