"""Frame-assignment multi-object tracking (thesis chapter 6): the model, stitching, windowed
tracking, MOTChallenge files, the learned similarities (logistic and message passing),
synthetic walkers, metrics and the classical baselines."""

# Each public name loads with its submodule on first use (the family's plugin module,
# which `qvision --help` imports, must not pull in scipy, networkx or torch).
from qvision.lazy import lazy_exports

_HOMES = {
    "hungarian_tracker": "baseline",
    "attraction_components": "components",
    "ExclusionFrameAssignmentMOT": "exclusion",
    "DEFAULT_MODEL_PATH": "features", "SimilarityModel": "features", "candidate_pairs": "features",
    "default_model": "features", "pair_features": "features",
    "evaluate": "metrics",
    "FrameAssignmentMOT": "model", "Tracking": "model", "split_interrupted": "model",
    "NMPSimilarity": "nmp", "default_nmp": "nmp",
    "TrackOutput": "pipeline", "default_similarity": "pipeline", "similarity_model": "pipeline",
    "track_detections": "pipeline", "write_sample": "pipeline",
    "MOTData": "motchallenge", "load_sequence": "motchallenge", "noisy_detections": "motchallenge",
    "read_mot": "motchallenge", "sample_sequence": "motchallenge", "strip_ids": "motchallenge",
    "write_mot": "motchallenge",
    "Matching": "stitching", "TrackStitching": "stitching",
    "SyntheticScenario": "synthetic", "synthetic_scenario": "synthetic",
    "SequenceTracking": "tracking", "plan_windows": "tracking", "split_window": "tracking",
    "track": "tracking",
    "walker_sequence": "walkers",
    "OnlineTracker": "online", "track_online": "online",
    "DetectorConditions": "conditions", "degrade": "conditions", "DEVELOPMENT_MATRIX": "conditions",
    "reconnect_fragments": "reconnect", "drop_shadow_tracks": "duplicates",
    "repair_crossings": "crossings", "split_identity_hops": "hops",
    "return_taken_continuations": "takeovers",
}


__all__ = ["FrameAssignmentMOT", "ExclusionFrameAssignmentMOT", "Tracking", "split_interrupted", "TrackStitching", "Matching",
           "SyntheticScenario", "synthetic_scenario", "SequenceTracking", "plan_windows", "track",
           "MOTData", "read_mot", "write_mot", "load_sequence", "sample_sequence",
           "noisy_detections", "strip_ids", "SimilarityModel", "candidate_pairs", "pair_features",
           "DEFAULT_MODEL_PATH",
           "default_model", "evaluate", "hungarian_tracker", "TrackOutput", "track_detections",
           "write_sample", "NMPSimilarity", "default_nmp", "default_similarity", "similarity_model",
           "split_window", "walker_sequence", "attraction_components", "OnlineTracker", "track_online",
           "DetectorConditions", "degrade", "DEVELOPMENT_MATRIX", "reconnect_fragments",
           "drop_shadow_tracks", "repair_crossings", "split_identity_hops", "return_taken_continuations"]

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
