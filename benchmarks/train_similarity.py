"""Train the shipped similarity model on TUD-Campus alone, and measure it on TUD-Stadtmitte.

Run: ``python benchmarks/train_similarity.py`` (writes
``problems/mot/data/similarity_tud_campus.json``). Training pairs come from TUD-Campus'
gt.txt, clean and with seeded detector noise (drops, jitter, false positives), so that the
model sees the kind of detections it will score. No other sequence is used for training;
TUD-Stadtmitte is held out to measure generalisation.
"""

from __future__ import annotations

import numpy as np

from qvision.problems.mot import (DEFAULT_MODEL_PATH, SimilarityModel, candidate_pairs,
                                  noisy_detections, read_mot, sample_sequence)
from qvision.problems.mot.features import pair_features

MAX_GAP = 10


def pair_accuracy(model: SimilarityModel, data) -> dict[str, float]:
    a, b = candidate_pairs(data.frames, MAX_GAP)
    same = (data.ids[a] == data.ids[b]) & (data.ids[a] >= 0)
    score = model.score(pair_features(data, a, b, model.max_gap))
    return {"pairs": int(len(a)), "accuracy": float(np.mean((score > 0) == same)),
            "true_positive_rate": float(np.mean(score[same] > 0)),
            "true_negative_rate": float(np.mean(score[~same] <= 0))}


def main() -> None:
    campus = read_mot(sample_sequence("TUD-Campus")["gt"])
    sequences = {"TUD-Campus gt": campus}
    for seed in range(8):  # seeds 0-7 here; the benchmarks' noisy copies use 2026
        for drop in (0.1, 0.25):
            sequences[f"TUD-Campus gt noise seed {seed} drop {drop}"] = noisy_detections(
                campus, drop_rate=drop, jitter=0.05, false_positives=0.1, seed=seed, keep_ids=True)
    model = SimilarityModel.train(sequences, max_gap=MAX_GAP)
    held_out = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    model.metrics["held_out_TUD-Stadtmitte"] = pair_accuracy(model, held_out)
    model.metrics["held_out_TUD-Stadtmitte_noisy"] = pair_accuracy(
        model, noisy_detections(held_out, false_positives=0.1, seed=99, keep_ids=True))
    model.trained_on = ["TUD-Campus"]
    model.save(DEFAULT_MODEL_PATH)
    print(f"saved {DEFAULT_MODEL_PATH}")
    for key, value in model.metrics.items():
        print(f"{key}: {value}")


if __name__ == "__main__":
    main()
