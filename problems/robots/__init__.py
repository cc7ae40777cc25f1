"""Tracklet-to-robot assignment (thesis chapter 5): the model, its front end from game
recordings, a synthetic game generator, MPIR, the greedy baseline and weight tuning."""

from .baseline import greedy_oracle
from .features import CostSettings, CostTerms, build_costs, field_trajectories
from .game import Camera, Game, GameLog, GroundTruth, Tracklets, load_game, save_game
from .metrics import MPIRScorer, mpir
from .model import Identification, TrackletAssignment
from .pipeline import IdentifyOutput, identify, solve_windowed
from .synthetic import GameSettings, generate_game, tracklet_truth

__all__ = ["TrackletAssignment", "Identification", "Camera", "Game", "GameLog", "GroundTruth",
           "Tracklets", "load_game", "save_game", "CostSettings", "CostTerms", "build_costs",
           "field_trajectories", "MPIRScorer", "mpir", "greedy_oracle", "identify", "IdentifyOutput",
           "solve_windowed", "GameSettings", "generate_game", "tracklet_truth"]
