"""A top view of a game: the robots' logged paths and the tracklets matched to them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qvision.files import save_figure

from .features import field_trajectories
from .game import Game

__all__ = ["plot_identification"]


def plot_identification(game: Game, robot: np.ndarray, path: str | Path, *,
                        seconds: float = 15.0, title: str = "") -> Path:
    """Fig. 5.3's top view of the first ``seconds`` of ``game``: each robot's logged path
    (dotted) and the tracklets in field coordinates (solid, in the colour of the robot
    ``robot[tracklet]`` they were assigned to; grey: unassigned). Saved atomically in the
    format of ``path``'s suffix."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    position, _ = field_trajectories(game)
    t, log = game.tracklets, game.log
    fig, ax = plt.subplots(figsize=(9, 6))
    colours = plt.cm.tab10(np.arange(log.num_robots) % 10)
    window = t.frame < seconds * game.fps
    for i in range(log.num_robots):
        mine = (log.robots == i) & (log.times < seconds)
        ax.plot(log.positions[mine, 0], log.positions[mine, 1], ":", color=colours[i], lw=1.5)
    for j in np.unique(t.tracklet[window]):
        rows = window & (t.tracklet == j)
        colour = colours[robot[j] % 10] if robot[j] >= 0 else (0.6, 0.6, 0.6, 1)
        ax.plot(position[rows, 0], position[rows, 1], "-", color=colour, lw=2)
        ax.annotate(f"{j}→{robot[j] if robot[j] >= 0 else '–'}", position[rows][0], fontsize=6)
    ax.set_xlim(-4.8, 4.8)
    ax.set_ylim(-3.3, 3.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{game.name}, first {seconds:g} s: log (dotted) and matched tracklets "
                 "(solid, robot colour; grey: unassigned)", fontsize=9)
    fig.tight_layout()
    try:
        return save_figure(fig, path)
    finally:
        plt.close(fig)
