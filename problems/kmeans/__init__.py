"""Balanced k-means (thesis chapter 7): the model, its baseline, tasks and metrics."""

from .baseline import BalancedKMeansFit, balanced_kmeans
from .enumeration import BalancedPartitions
from .metrics import align_labels, clustering_scores
from .model import BalancedKMeans, Clustering
from .synthetic import ClusteringTask, generate_clusters

__all__ = ["BalancedKMeans", "Clustering", "BalancedPartitions", "BalancedKMeansFit",
           "balanced_kmeans", "ClusteringTask", "generate_clusters", "align_labels",
           "clustering_scores"]
