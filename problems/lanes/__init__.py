"""Lane assignment and action labelling of vehicle trajectories (thesis chapter 2): lane
maps, a synthetic urban generator, the lane-graph HMM as a problem family, Viterbi, and the
actions read off the decoded lanes."""

from .actions import (Annotation, action_probabilities, block_sequences, extract_actions,
                      likely_sequences, ordered_sequence, path_posterior)
from .annotate import (Annotated, action_metrics, annotate_all, annotate_one, read_trajectories,
                       write_trajectories)
from .generator import ACTIONS, Trajectory, UrbanMap, drive, drive_many, urban_map
from .lanemap import LaneMap, read_map, write_map
from .model import LaneAssignment, LanePath, transition_matrix
from .plot import plot_annotations
from .viterbi import ViterbiSolver, best_paths, forward_backward, log_partition, viterbi

__all__ = ["LaneMap", "read_map", "write_map", "UrbanMap", "urban_map", "Trajectory", "drive",
           "drive_many", "ACTIONS", "LaneAssignment", "LanePath", "transition_matrix", "viterbi",
           "best_paths", "forward_backward", "log_partition", "ViterbiSolver", "Annotation",
           "extract_actions", "ordered_sequence", "likely_sequences", "block_sequences",
           "action_probabilities", "path_posterior", "Annotated", "annotate_one", "annotate_all",
           "action_metrics", "read_trajectories", "write_trajectories", "plot_annotations"]
