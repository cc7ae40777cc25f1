"""Problem families. Each lives in its own subpackage with its front end, baseline and metrics."""

from qvision.hookspecs import hookimpl

from .kmeans import (BalancedKMeans, Clustering, ClusteringTask, balanced_kmeans,
                     clustering_scores, generate_clusters)
from .mot import FrameAssignmentMOT, TrackStitching, Tracking, synthetic_scenario

__all__ = ["BalancedKMeans", "Clustering", "ClusteringTask", "balanced_kmeans",
           "clustering_scores", "generate_clusters", "FrameAssignmentMOT", "Tracking",
           "TrackStitching", "synthetic_scenario"]


@hookimpl
def register_problems(register):
    register(BalancedKMeans)
    register(FrameAssignmentMOT)
    register(TrackStitching)
