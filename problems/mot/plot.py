"""A picture of a tracking: every track's horizontal position over time, so identity
switches (a line jumping between people) and fragments (a person's path in several
colours) show at a glance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qvision.files import write_atomic

from .filling import FILLED_CONF
from .motchallenge import MOTData

__all__ = ["plot_tracks"]


def plot_tracks(tracks: MOTData, path: str | Path, *, title: str = "") -> int:
    """Save an x–t plot of ``tracks`` (box centre x against frame, one colour per track;
    filled boxes dotted) as PNG at ``path``, atomically. Returns the number of tracks drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, ax = plt.subplots(figsize=(10, 5))
    colours = plt.get_cmap("tab20").colors
    ids = np.unique(tracks.ids)
    centre = tracks.boxes[:, 0] + tracks.boxes[:, 2] / 2
    for k, t in enumerate(ids):
        mine = np.flatnonzero(tracks.ids == t)
        mine = mine[np.argsort(tracks.frames[mine], kind="stable")]
        colour = colours[k % len(colours)]
        ax.plot(tracks.frames[mine], centre[mine], "-", color=colour, lw=1.2, label=str(t))
        filled = mine[tracks.conf[mine] == FILLED_CONF]
        ax.plot(tracks.frames[filled], centre[filled], ".", color=colour, ms=3)
    ax.set_xlabel("frame")
    ax.set_ylabel("box centre x (pixels)")
    ax.set_title(title or f"{len(ids)} tracks (dots: boxes filled in gaps)")
    if len(ids) <= 20:
        ax.legend(title="track", fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        write_atomic(path, lambda temporary: fig.savefig(temporary, dpi=110, format="png"), suffix=".png")
    finally:
        plt.close(fig)
    return len(ids)
