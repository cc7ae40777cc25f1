"""A picture of a lane map with trajectories coloured by their decoded actions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qvision.files import save_figure

from .generator import ACTIONS
from .lanemap import LaneMap

__all__ = ["plot_annotations"]

COLOURS = {"cruise": "tab:grey", "turn_left": "tab:blue", "turn_right": "tab:orange",
           "lane_change_left": "tab:green", "lane_change_right": "tab:red"}


def plot_annotations(lane_map: LaneMap, trajectories: list[tuple[np.ndarray, np.ndarray]],
                     path: str | Path, *, title: str = "") -> Path:
    """Save the map's centre lines and each ``(positions (T, 2), actions (T,))`` as dots in
    their action's colour, zoomed to the trajectories, in the format of ``path``'s suffix
    (atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    for sid in lane_map.ids:
        line = lane_map.graph.nodes[sid]["polyline"]
        turn = lane_map.graph.nodes[sid]["turn"]
        ax.plot(line[:, 0], line[:, 1], "-", color="0.8" if turn == "straight" else "0.65", lw=0.8)
    points = np.vstack([p for p, _ in trajectories]) if trajectories else np.zeros((0, 2))
    for positions, actions in trajectories:
        for k, name in enumerate(ACTIONS):
            mine = np.asarray(actions) == k
            ax.scatter(positions[mine, 0], positions[mine, 1], s=6, color=COLOURS[name])
    for name in ACTIONS:
        ax.scatter([], [], s=12, color=COLOURS[name], label=name.replace("_", " "))
    if len(points):
        lo, hi = points.min(0) - 15, points.max(0) + 15
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title or "decoded actions")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        save_figure(fig, path)
    finally:
        plt.close(fig)
    return path
