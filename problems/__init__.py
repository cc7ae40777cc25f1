"""Problem families. Each lives in its own subpackage with its front end, baseline and metrics."""

from qvision.hookspecs import hookimpl

from .kmeans import (BalancedKMeans, Clustering, ClusteringTask, balanced_kmeans,
                     clustering_scores, generate_clusters)

__all__ = ["BalancedKMeans", "Clustering", "ClusteringTask", "balanced_kmeans",
           "clustering_scores", "generate_clusters"]


@hookimpl
def register_problems(register):
    register(BalancedKMeans)
