"""A picture of a tracking: every track's horizontal position over time, so identity
switches (a line jumping between people) and fragments (a person's path in several
colours) show at a glance, and a few frames' boxes, to see who is where."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qvision.files import save_figure

from .config import FILLED_CONF
from .motchallenge import MOTData

__all__ = ["plot_tracks", "tracks_figure", "snapshot_frames"]


def snapshot_frames(tracks: MOTData, count: int) -> np.ndarray:
    """``count`` frames spread evenly over the frames that hold boxes (fewer if fewer do)."""
    frames = np.unique(tracks.frames)
    if not len(frames) or count <= 0:
        return frames[:0]
    return frames[np.unique(np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int))]


def tracks_figure(tracks: MOTData, *, title: str = "", snapshots: int = 4):
    """The figure of :func:`plot_tracks`: an x–t plot on top and, below it, the boxes of
    ``snapshots`` frames (:func:`snapshot_frames`) in image coordinates, in their tracks'
    colours and labelled with their ids (filled boxes dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    shown = snapshot_frames(tracks, snapshots)
    columns = max(len(shown), 1)
    fig = plt.figure(figsize=(10, 8 if len(shown) else 5))
    grid = fig.add_gridspec(2 if len(shown) else 1, columns, height_ratios=[5, 3] if len(shown) else [1])
    ax = fig.add_subplot(grid[0, :])
    colours = plt.get_cmap("tab20").colors
    ids = np.unique(tracks.ids)
    colour_of = {t: colours[k % len(colours)] for k, t in enumerate(ids)}
    centre = tracks.boxes[:, 0] + tracks.boxes[:, 2] / 2
    for t in ids:
        mine = np.flatnonzero(tracks.ids == t)
        mine = mine[np.argsort(tracks.frames[mine], kind="stable")]
        ax.plot(tracks.frames[mine], centre[mine], "-", color=colour_of[t], lw=1.2, label=str(t))
        filled = mine[tracks.conf[mine] == FILLED_CONF]
        ax.plot(tracks.frames[filled], centre[filled], ".", color=colour_of[t], ms=3)
    for frame in shown:
        ax.axvline(frame, color="0.7", lw=0.8, ls=":")
    ax.set_xlabel("frame")
    ax.set_ylabel("box centre x (pixels)")
    ax.set_title(title or f"{len(ids)} tracks (dots: boxes filled in gaps)")
    if 0 < len(ids) <= 20:
        ax.legend(title="track", fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if len(tracks):
        lo, hi = tracks.boxes[:, :2].min(0), (tracks.boxes[:, :2] + tracks.boxes[:, 2:]).max(0)
    for k, frame in enumerate(shown):
        panel = fig.add_subplot(grid[1, k])
        for row in np.flatnonzero(tracks.frames == frame):
            x, y, w, h = tracks.boxes[row]
            panel.add_patch(Rectangle((x, y), w, h, fill=False, color=colour_of[tracks.ids[row]],
                                      ls="--" if tracks.conf[row] == FILLED_CONF else "-", lw=1.2))
            panel.text(x, y, str(tracks.ids[row]), fontsize=6, color=colour_of[tracks.ids[row]], va="bottom")
        panel.set_xlim(lo[0], hi[0])
        panel.set_ylim(hi[1], lo[1])  # image rows grow downwards
        panel.set_aspect("equal")
        panel.set_title(f"frame {frame}", fontsize=8)
        panel.tick_params(labelsize=6)
    fig.tight_layout()
    return fig


def plot_tracks(tracks: MOTData, path: str | Path, *, title: str = "", snapshots: int = 4) -> int:
    """Save :func:`tracks_figure` of ``tracks`` at ``path``, atomically, in the format its
    suffix names (PNG, PDF, SVG, JPEG). Returns the number of tracks drawn."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fig = tracks_figure(tracks, title=title, snapshots=snapshots)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        save_figure(fig, path)
    finally:
        plt.close(fig)
    return len(np.unique(tracks.ids))
