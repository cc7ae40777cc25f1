"""Boxes for the frames a detector missed inside a track, by constant-velocity
interpolation (the thesis lists interpolation during occlusions as future work, 6.5).

Trackers that keep predicting a box while a person is unseen turn most misses into hits; a
tracker that only labels the boxes it is given cannot. Filling the gaps inside each track
is the same idea without extrapolating past a track's ends.
"""

from __future__ import annotations

import numpy as np

from .config import FILLED_CONF
from .motchallenge import MOTData

__all__ = ["fill_gaps", "FILLED_CONF"]



def fill_gaps(tracks: MOTData, max_fill: int | None = None) -> MOTData:
    """``tracks`` plus one box per missed frame between consecutive boxes of a track.

    Each filled box is the linear interpolation of the two boxes around the gap (constant
    velocity of position and size) and carries :data:`FILLED_CONF`. Gaps longer than
    ``max_fill`` missed frames stay empty (``None``: fill every gap). Rows are returned
    sorted by frame, then id.
    """
    order = np.lexsort((tracks.frames, tracks.ids))
    frames, ids, boxes = tracks.frames[order], tracks.ids[order], tracks.boxes[order]
    step = np.diff(frames)
    same = ids[1:] == ids[:-1]
    missing = np.where(same & (step > 1), step - 1, 0)
    if max_fill is not None:
        missing[missing > max_fill] = 0
    count = int(missing.sum())
    if not count:
        return tracks.subset(np.lexsort((tracks.ids, tracks.frames)))
    gap = np.repeat(np.arange(len(missing)), missing)
    offset = np.arange(count) - np.repeat(np.cumsum(missing) - missing, missing) + 1  # 1..missing
    fraction = (offset / (missing[gap] + 1))[:, None]
    new_boxes = boxes[gap] + fraction * (boxes[gap + 1] - boxes[gap])
    out = MOTData(np.concatenate([tracks.frames, frames[gap] + offset]),
                  np.concatenate([tracks.ids, ids[gap]]),
                  np.vstack([tracks.boxes, new_boxes]),
                  np.concatenate([tracks.conf, np.full(count, FILLED_CONF)]))
    return out.subset(np.lexsort((out.ids, out.frames)))
