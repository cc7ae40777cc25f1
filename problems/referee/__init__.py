"""Referee signals (thesis chapter 3) on body keypoints: the signals, a multi-domain
generator of referees seen by robots, a light recogniser in torch, and the fusion of
several robots' views as a chain problem any qvision solver decodes."""

# Each public name loads with its submodule on first use (the family's plugin module,
# which `qvision --help` imports, must not pull in scipy or torch).
from qvision.lazy import lazy_exports

_HOMES = {
    "SIGNALS": "signals", "NUM_CLASSES": "signals", "GESTURES": "signals", "DIRECTIONS": "signals",
    "Performer": "body", "JOINTS": "body",
    "Camera": "views", "DetectorSettings": "views",
    "DOMAINS": "generator", "RefereeSamples": "generator", "generate_domain": "generator",
    "Recogniser": "recogniser", "TrainingSettings": "recogniser", "train": "recogniser",
    "load_recogniser": "recogniser", "shipped_recogniser": "recogniser", "accuracy_report": "recogniser",
    "RefereeStream": "streams", "generate_stream": "streams", "observe": "streams", "step_truth": "streams",
    "RefereeFusion": "fusion", "FusionSettings": "fusion", "Reliability": "fusion", "fit_fusion": "fusion",
    "fit_temperature": "fusion", "signal_accuracy": "fusion", "voted_accuracy": "fusion",
    "shipped_fusion": "fusion",
    "save_samples": "folders", "load_samples": "folders", "save_stream": "folders", "load_stream": "folders",
}

__all__ = sorted(_HOMES)

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
