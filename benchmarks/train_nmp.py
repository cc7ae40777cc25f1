"""Train the shipped NMP similarity on development data under drawn detectors; write its card.

Run: ``python benchmarks/train_nmp.py`` (needs ``pip install -e ".[torch]"``; a few minutes
on two CPU cores). Writes ``problems/mot/data/nmp_similarity.npz`` and the card
``problems/mot/data/nmp_similarity.md``.

Training data: ``_training.training_sequences`` — TUD-Campus ground truth and synthetic
walkers, each under detectors drawn over the development matrix's ranges (miss models,
confidence models, false-positive models, jitter, box-size bias, occlusion). The card's
held-out figures come from walker seeds 200–203 and from TUD-Stadtmitte, which nothing was
trained or tuned on.
"""

from __future__ import annotations

import time

import numpy as np
from _training import TRAINED_ON, training_sequences

from qvision.files import write_text_atomic
from qvision.problems.mot import read_mot, sample_sequence
from qvision.problems.mot.conditions import DEVELOPMENT_MATRIX, clean_walkers, degrade
from qvision.problems.mot.nmp import (
    DEFAULT_NMP_PATH,
    EDGE_FEATURES,
    NODE_FEATURES,
    NMPSimilarity,
)

EPOCHS = 30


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
             f"- Trained on ({num_sequences} sequences): {'; '.join(TRAINED_ON)}",
             "- No feature reads the detector's confidence",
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
    held = DEVELOPMENT_MATRIX["misses 35%, constant, FP near"]
    for seed in range(200, 204):
        model.metrics[f"walkers seed {seed}, {held.describe()} (held out)"] = pair_metrics(
            model, degrade(clean_walkers(seed, people=12), held, seed=seed, keep_ids=True))
    stadtmitte = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    model.metrics["TUD-Stadtmitte gt (held out)"] = pair_metrics(model, stadtmitte)
    model.metrics["TUD-Stadtmitte, everything cell (held out)"] = pair_metrics(
        model, degrade(stadtmitte, DEVELOPMENT_MATRIX["everything"], seed=99, keep_ids=True))
    model.trained_on = TRAINED_ON
    model.save(DEFAULT_NMP_PATH)
    text = card(model, seconds, len(sequences))
    write_text_atomic(DEFAULT_NMP_PATH.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
