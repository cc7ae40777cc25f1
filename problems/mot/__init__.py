"""Frame-assignment multi-object tracking (thesis chapter 6)."""

from .model import FrameAssignmentMOT, Tracking
from .synthetic import SyntheticScenario, synthetic_scenario

__all__ = ["FrameAssignmentMOT", "Tracking", "SyntheticScenario", "synthetic_scenario"]
