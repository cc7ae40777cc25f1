"""Train the shipped logistic similarity on the development training set; measure it held out.

Run: ``python benchmarks/train_similarity.py`` (writes
``problems/mot/data/similarity_logistic.json``). Training pairs come from
``_training.training_sequences`` (TUD-Campus ground truth and walkers under drawn detector
conditions), the same data as the NMP model's. TUD-Stadtmitte is held out to measure
generalisation.
"""

from __future__ import annotations

import numpy as np
from _training import TRAINED_ON, training_sequences

from qvision.problems.mot import (
    DEFAULT_MODEL_PATH,
    SimilarityModel,
    candidate_pairs,
    read_mot,
    sample_sequence,
)
from qvision.problems.mot.conditions import DEVELOPMENT_MATRIX, degrade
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
    model = SimilarityModel.train(training_sequences(), max_gap=MAX_GAP)
    held_out = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    model.metrics["held_out_TUD-Stadtmitte"] = pair_accuracy(model, held_out)
    model.metrics["held_out_TUD-Stadtmitte_everything_cell"] = pair_accuracy(
        model, degrade(held_out, DEVELOPMENT_MATRIX["everything"], seed=99, keep_ids=True))
    model.trained_on = TRAINED_ON
    model.save(DEFAULT_MODEL_PATH)
    print(f"saved {DEFAULT_MODEL_PATH}")
    for key, value in model.metrics.items():
        print(f"{key}: {value}")


if __name__ == "__main__":
    main()
