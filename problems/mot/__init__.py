"""Frame-assignment multi-object tracking (thesis chapter 6): the model, stitching, windowed
tracking, MOTChallenge files, the learned similarities (logistic and message passing),
synthetic walkers, metrics and the classical baselines.

``track_detections`` runs the tracker's named stages (:mod:`.stages`) with one
:class:`~.config.TrackingConfig`; each repair stage has a module named for what it does
(``motion_links``, ``velocity_jumps``, ``reidentify``, ``hand_backs``, ``crossings``,
``double_boxes``), and what they share is in :mod:`.kinematics`."""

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
    "TrackOutput": "tracker", "default_similarity": "similarity_models",
    "similarity_model": "similarity_models", "track_detections": "tracker", "write_sample": "tracker",
    "TrackingConfig": "config", "TRACKING": "config", "Tracks": "stages", "STAGES": "stages",
    "MOTData": "motchallenge", "load_sequence": "motchallenge", "noisy_detections": "motchallenge",
    "read_mot": "motchallenge", "sample_sequence": "motchallenge", "strip_ids": "motchallenge",
    "write_mot": "motchallenge",
    "Matching": "window_stitching", "TrackStitching": "window_stitching",
    "SyntheticScenario": "synthetic", "synthetic_scenario": "synthetic",
    "SequenceTracking": "window_solve", "plan_windows": "window_solve", "split_window": "window_solve",
    "track": "window_solve",
    "walker_sequence": "walkers",
    "OnlineTracker": "online_tracker", "track_online": "online_tracker",
    "DetectorConditions": "conditions", "degrade": "conditions", "DEVELOPMENT_MATRIX": "conditions",
    "reconnect_fragments": "reidentify", "drop_shadow_tracks": "double_boxes",
    "repair_crossings": "crossings", "split_identity_hops": "velocity_jumps",
    "return_taken_continuations": "hand_backs",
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
           "drop_shadow_tracks", "repair_crossings", "split_identity_hops", "return_taken_continuations",
           "TrackingConfig", "TRACKING", "Tracks", "STAGES"]

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
