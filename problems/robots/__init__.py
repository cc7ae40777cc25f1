"""Tracklet-to-robot assignment (thesis chapter 5): the model, its front end from game
recordings, a synthetic game generator, MPIR, the greedy baseline and weight tuning."""

# Each public name loads with its submodule on first use (the family's plugin module,
# which `qvision --help` imports, must not pull in scipy, networkx or torch).
from qvision.lazy import lazy_exports

_HOMES = {
    "greedy_oracle": "baseline",
    "CostSettings": "features", "CostTerms": "features", "build_costs": "features",
    "field_trajectories": "features",
    "Camera": "game", "Game": "game", "GameLog": "game", "GroundTruth": "game", "Tracklets": "game",
    "load_game": "game", "save_game": "game",
    "MPIRScorer": "metrics", "mpir": "metrics", "tracklet_quality": "metrics", "TrackletQuality": "metrics",
    "Identification": "model", "TrackletAssignment": "model",
    "IdentifyOutput": "pipeline", "identify": "pipeline", "solve_windowed": "pipeline",
    "solve_certified": "pipeline",
    "GameSettings": "synthetic", "generate_game": "synthetic", "tracklet_truth": "synthetic",
}


__all__ = ["TrackletAssignment", "Identification", "Camera", "Game", "GameLog", "GroundTruth",
           "Tracklets", "load_game", "save_game", "CostSettings", "CostTerms", "build_costs",
           "field_trajectories", "MPIRScorer", "mpir", "greedy_oracle", "identify", "IdentifyOutput",
           "solve_windowed", "solve_certified", "GameSettings", "generate_game", "tracklet_truth", "tracklet_quality",
           "TrackletQuality"]

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
