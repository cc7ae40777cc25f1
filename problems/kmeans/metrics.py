"""Agreement of a clustering with ground truth (thesis 7.4.2)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["align_labels", "clustering_scores"]


def align_labels(labels, reference, num_clusters: int | None = None) -> np.ndarray:
    """Relabel ``labels`` by the cluster permutation that agrees most with ``reference``."""
    labels = np.asarray(labels)
    reference = np.asarray(reference)
    k = num_clusters or int(max(labels.max(), reference.max())) + 1
    overlap = np.zeros((k, k))
    np.add.at(overlap, (labels, reference), 1)
    rows, cols = linear_sum_assignment(-overlap)
    mapping = np.empty(k, dtype=np.int64)
    mapping[rows] = cols
    return mapping[labels]


def clustering_scores(labels, truth) -> dict[str, float]:
    """Accuracy (identical up to relabelling), point agreement, completeness, ARI and FMI."""
    # imported here: sklearn loads slowly, and the CLI lists families
    from sklearn import metrics

    labels = np.asarray(labels)
    truth = np.asarray(truth)
    aligned = align_labels(labels, truth)
    return {
        "accuracy": float(np.array_equal(aligned, truth)),
        "point_agreement": float(np.mean(aligned == truth)),
        "completeness": float(metrics.completeness_score(truth, labels)),
        "adjusted_rand": float(metrics.adjusted_rand_score(truth, labels)),
        "fowlkes_mallows": float(metrics.fowlkes_mallows_score(truth, labels)),
    }
