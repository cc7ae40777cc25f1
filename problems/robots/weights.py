"""The cost weights qvision ships, tuned by PSO on synthetic training games (seeds in the
file's ``fitted_on``); see benchmarks/repro_robots.py."""

from __future__ import annotations

import json
from importlib import resources

from .model import check_weights

__all__ = ["shipped_weights", "EQUAL_WEIGHTS"]

EQUAL_WEIGHTS = ({"loc": 0.2, "team": 0.2, "fallen": 0.2, "duration": 0.2, "cont": 0.2}, -0.2)


def shipped_weights() -> tuple[dict[str, float], float]:
    """``(weights, offset)`` from ``data/weights.json``; equal weights until one is tuned."""
    path = resources.files(__package__) / "data" / "weights.json"
    if not path.is_file():
        return dict(EQUAL_WEIGHTS[0]), EQUAL_WEIGHTS[1]
    data = json.loads(path.read_text())
    return check_weights(data["weights"], data["offset"])
