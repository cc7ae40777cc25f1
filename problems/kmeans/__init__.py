"""Balanced k-means (thesis chapter 7): the model, its baseline, tasks and metrics."""

# Each public name loads with its submodule on first use (the family's plugin module,
# which `qvision --help` imports, must not pull in scipy, networkx or torch).
from qvision.lazy import lazy_exports

_HOMES = {
    "BalancedKMeansFit": "baseline", "balanced_kmeans": "baseline",
    "BalancedPartitions": "qvision.program.spaces",  # a generic space: the compiled program holds it
    "align_labels": "metrics", "clustering_scores": "metrics",
    "BalancedKMeans": "model", "Clustering": "model",
    "ClusteringTask": "synthetic", "generate_clusters": "synthetic",
}


__all__ = ["BalancedKMeans", "Clustering", "BalancedPartitions", "BalancedKMeansFit",
           "balanced_kmeans", "ClusteringTask", "generate_clusters", "align_labels",
           "clustering_scores"]

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
