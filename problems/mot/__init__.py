"""Frame-assignment multi-object tracking (thesis chapter 6): the model, stitching, windowed
tracking, MOTChallenge files, the learned similarities (logistic and message passing),
synthetic walkers, metrics and the classical baselines."""

from .baseline import hungarian_tracker
from .components import attraction_components
from .exclusion import ExclusionFrameAssignmentMOT
from .features import (DEFAULT_MODEL_PATH, SimilarityModel, candidate_pairs, default_model,
                       pair_features)
from .metrics import evaluate
from .model import FrameAssignmentMOT, Tracking, split_interrupted
from .nmp import NMPSimilarity, default_nmp
from .pipeline import TrackOutput, default_similarity, similarity_model, track_detections, write_sample
from .motchallenge import (MOTData, load_sequence, noisy_detections, read_mot, sample_sequence,
                           strip_ids, write_mot)
from .stitching import Matching, TrackStitching
from .synthetic import SyntheticScenario, synthetic_scenario
from .tracking import SequenceTracking, plan_windows, split_window, track
from .walkers import walker_sequence

__all__ = ["FrameAssignmentMOT", "ExclusionFrameAssignmentMOT", "Tracking", "split_interrupted", "TrackStitching", "Matching",
           "SyntheticScenario", "synthetic_scenario", "SequenceTracking", "plan_windows", "track",
           "MOTData", "read_mot", "write_mot", "load_sequence", "sample_sequence",
           "noisy_detections", "strip_ids", "SimilarityModel", "candidate_pairs", "pair_features",
           "DEFAULT_MODEL_PATH",
           "default_model", "evaluate", "hungarian_tracker", "TrackOutput", "track_detections",
           "write_sample", "NMPSimilarity", "default_nmp", "default_similarity", "similarity_model",
           "split_window", "walker_sequence", "attraction_components"]
