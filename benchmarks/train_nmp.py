"""Train the shipped NMP similarity on TUD-Campus and synthetic walkers; write its model card.

Run: ``python benchmarks/train_nmp.py`` (needs ``pip install -e ".[torch]"``; about two
minutes on two CPU cores). Writes ``problems/mot/data/nmp_similarity.pt`` and the card
``problems/mot/data/nmp_similarity.md``.

Training data: TUD-Campus gt.txt, clean and with seeded detector noise (seeds 0–7, as the
logistic model), and 24 walker sequences (:func:`~qvision.problems.mot.walkers.walker_sequence`,
seeds 0–23, crowd size, speed, drops, missed stretches and false positives drawn from seed 0).
Walker seeds 100–103 were used while developing; the card's synthetic figures come from
seeds 200–203, which were not. TUD-Stadtmitte is never trained or tuned on; its pair
accuracy is measured for the card only.
"""

from __future__ import annotations

import time

import numpy as np

from qvision.files import write_text_atomic
from qvision.problems.mot import noisy_detections, read_mot, sample_sequence
from qvision.problems.mot.nmp import DEFAULT_NMP_PATH, EDGE_FEATURES, NODE_FEATURES, NMPSimilarity
from qvision.problems.mot.walkers import walker_sequence

EPOCHS = 40


def training_sequences() -> dict:
    campus = read_mot(sample_sequence("TUD-Campus")["gt"])
    sequences = {"TUD-Campus gt": campus}
    for seed in range(8):
        for drop in (0.1, 0.25):
            sequences[f"TUD-Campus gt noise seed {seed} drop {drop}"] = noisy_detections(
                campus, drop_rate=drop, jitter=0.05, false_positives=0.1, seed=seed, keep_ids=True)
    draw = np.random.default_rng(0)
    for seed in range(24):
        sequences[f"walkers seed {seed}"] = walker_sequence(
            frames=150, people=int(draw.integers(4, 16)), drop_rate=float(draw.uniform(0, 0.3)),
            stretches=float(draw.uniform(0, 2)), speed=float(draw.uniform(0.002, 0.012)),
            false_positives=float(draw.uniform(0, 0.1)), seed=seed)
    return sequences


def pair_metrics(model: NMPSimilarity, data) -> dict[str, float]:
    a, b, p = model.edge_probability(data)
    same = (data.ids[a] == data.ids[b]) & (data.ids[a] >= 0)
    return {"pairs": int(len(a)), "accuracy": round(float(np.mean((p > 0.5) == same)), 4),
            "true_positive_rate": round(float(np.mean(p[same] > 0.5)), 4),
            "true_negative_rate": round(float(np.mean(p[~same] <= 0.5)), 4)}


def card(model: NMPSimilarity, seconds: float, num_sequences: int) -> str:
    lines = ["# NMP similarity: model card", "",
             "Edge classifier by neural message passing over the detection graph (thesis 4.2.2,",
             "eq. 4.1, 4.3, 4.4; no track nodes, mean aggregation). Written by",
             "`python benchmarks/train_nmp.py`; load with `NMPSimilarity.load` or",
             "`qvision track ... --model nmp`.", "",
             f"- Node features: {', '.join(NODE_FEATURES)} (velocities in box heights per frame,",
             "  from the motion tracker's tracks)",
             f"- Edge features: {', '.join(EDGE_FEATURES)}",
             f"- Graph: pairs within {model.max_gap} frames; {model.steps} message-passing steps, "
             f"{model.hidden} hidden units",
             "- Score: 2·p − 1 (the log-odds, scaled, tracked worse on the development walkers)",
             f"- Trained on ({num_sequences} sequences): TUD-Campus gt clean and noisy "
             "(seeds 0–7), walker sequences seeds 0–23",
             f"- Training: {model.metrics['epochs']} epochs, seed {model.metrics['seed']}, "
             f"{seconds:.0f} s on this machine's CPU", "", "| data | pairs | accuracy | TPR | TNR |",
             "|---|---|---|---|---|"]
    for name, m in model.metrics.items():
        if isinstance(m, dict):
            lines.append(f"| {name} | {m['pairs']} | {m['accuracy']} | {m['true_positive_rate']} | "
                         f"{m['true_negative_rate']} |")
    lines += ["", f"Training pairs: {model.metrics['train_pairs']} ({model.metrics['positive_pairs']} "
              f"same object), training accuracy {model.metrics['train_accuracy']:.4f}.",
              "TUD-Stadtmitte rows are measurements only: nothing was chosen on them."]
    return "\n".join(lines) + "\n"


def main() -> None:
    sequences = training_sequences()
    start = time.perf_counter()
    model = NMPSimilarity.train(sequences, epochs=EPOCHS, progress=True)
    seconds = time.perf_counter() - start
    for seed in range(200, 204):
        model.metrics[f"walkers seed {seed} (held out)"] = pair_metrics(
            model, walker_sequence(frames=150, people=12, seed=seed))
    stadtmitte = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    model.metrics["TUD-Stadtmitte gt (held out)"] = pair_metrics(model, stadtmitte)
    model.metrics["TUD-Stadtmitte gt noisy (held out)"] = pair_metrics(
        model, noisy_detections(stadtmitte, false_positives=0.1, seed=99, keep_ids=True))
    model.trained_on = ["TUD-Campus", "walkers seeds 0-23"]
    model.save(DEFAULT_NMP_PATH)
    text = card(model, seconds, len(sequences))
    write_text_atomic(DEFAULT_NMP_PATH.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
