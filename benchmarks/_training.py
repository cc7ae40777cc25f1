"""The sequences the shipped similarities are trained on: development ground truth under
randomly drawn detector conditions (:func:`~qvision.problems.mot.conditions.random_conditions`).

TUD-Campus ground truth (clean, and under 16 drawn detectors, seeds 0–15) and 32 walker
sequences (seeds 0–31; crowd size 4–24, speed and detector drawn from seed 0). None of
these seeds is one the development matrix (7000+) or the held-out rows (9000+) use, and
TUD-Stadtmitte is never among them.
"""

from __future__ import annotations

import numpy as np

from qvision.problems.mot import read_mot, sample_sequence
from qvision.problems.mot.conditions import clean_walkers, degrade, random_conditions

TRAINED_ON = ["TUD-Campus gt under 16 drawn detectors (seeds 0-15)",
              "walkers seeds 0-31 under drawn detectors"]


def training_sequences() -> dict:
    """Labelled detections (ids of true boxes kept, false ones −1), by name."""
    campus = read_mot(sample_sequence("TUD-Campus")["gt"])
    sequences = {"TUD-Campus gt": campus}
    draw = np.random.default_rng(0)
    for seed in range(16):
        conditions = random_conditions(draw)
        sequences[f"TUD-Campus gt, {conditions.describe()}, seed {seed}"] = degrade(
            campus, conditions, seed=seed, keep_ids=True)
    for seed in range(32):
        gt = clean_walkers(seed, people=int(draw.integers(4, 25)), speed=float(draw.uniform(0.002, 0.012)))
        conditions = random_conditions(draw)
        sequences[f"walkers seed {seed}, {conditions.describe()}"] = degrade(
            gt, conditions, seed=seed, keep_ids=True)
    return sequences
