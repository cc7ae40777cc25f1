"""Lane assignment and action labelling of vehicle trajectories (thesis chapter 2): lane
maps, a synthetic urban generator, the lane-graph HMM as a problem family, Viterbi, and the
actions read off the decoded lanes."""

# Each public name loads with its submodule on first use (the family's plugin module,
# which `qvision --help` imports, must not pull in scipy, networkx or torch).
from qvision.lazy import lazy_exports

_HOMES = {
    "Annotation": "actions", "action_probabilities": "actions", "block_sequences": "actions",
    "extract_actions": "actions", "likely_sequences": "actions", "ordered_sequence": "actions",
    "path_posterior": "actions",
    "Annotated": "annotate", "action_metrics": "annotate", "annotate_all": "annotate",
    "annotate_one": "annotate", "read_trajectories": "annotate", "write_trajectories": "annotate",
    "ACTIONS": "generator", "Trajectory": "generator", "UrbanMap": "generator",
    "drive": "generator", "drive_many": "generator", "urban_map": "generator",
    "LaneMap": "lanemap", "read_map": "lanemap", "write_map": "lanemap",
    "LaneAssignment": "model", "LanePath": "model", "transition_matrix": "model",
    "plot_annotations": "plot",
    "best_paths": "decoding", "forward_backward": "decoding",
    "log_partition": "decoding", "viterbi": "decoding",
}


__all__ = ["LaneMap", "read_map", "write_map", "UrbanMap", "urban_map", "Trajectory", "drive",
           "drive_many", "ACTIONS", "LaneAssignment", "LanePath", "transition_matrix", "viterbi",
           "best_paths", "forward_backward", "log_partition", "Annotation",
           "extract_actions", "ordered_sequence", "likely_sequences", "block_sequences",
           "action_probabilities", "path_posterior", "Annotated", "annotate_one", "annotate_all",
           "action_metrics", "read_trajectories", "write_trajectories", "plot_annotations"]

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
