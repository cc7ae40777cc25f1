"""Tracks that shadow another: a detector that fires twice on one person makes a second,
short track that sits on the first one's boxes frame after frame. Such a track is a false
positive (MOTChallenge counts one box per person), and left in, it takes the person's id
whenever the two swap. A real crossing overlaps two people for a few frames, not for most
of a track's life, so the share of a track's frames spent on another track tells them apart.
"""

from __future__ import annotations

import numpy as np

from .features import overlapping_track_pairs

__all__ = ["drop_shadow_tracks", "SHADOW_IOU", "SHADOW_SHARE"]

# A box overlapping another track's box of its frame by more than this sits on it.
SHADOW_IOU = 0.3
# A track whose boxes sit on one longer track in more than this share of its frames is a
# duplicate of that track. On the development matrix (tracks after re-identification), 0.8
# gained 2.3 IDF1 in the duplicates cell and lost at most 0.9 elsewhere (people walking side
# by side on TUD-Campus); 0.6 gained 4.0 there but lost 1.7 elsewhere.
SHADOW_SHARE = 0.8


def drop_shadow_tracks(labels, frames, boxes, *, min_iou: float = SHADOW_IOU,
                       share: float = SHADOW_SHARE) -> np.ndarray:
    """``labels`` with every track that shadows a longer one set to ``-1``.

    >>> frames = np.repeat(np.arange(10), 2)
    >>> boxes = np.tile([[0.0, 0, 20, 50], [4, 2, 20, 50]], (10, 1))   # a box and its double
    >>> labels = np.tile([0, 1], 10)
    >>> labels[1::2][:3] = -1   # the double starts later: a shorter track
    >>> drop_shadow_tracks(labels, frames, boxes).tolist() == [0, -1] * 10
    True
    """
    labels = np.asarray(labels, dtype=np.int64).copy()
    frames = np.asarray(frames, dtype=np.int64)
    boxes = np.asarray(boxes, dtype=float)
    a, b = overlapping_track_pairs(labels, frames, boxes, min_iou)
    if not len(a):
        return labels
    ids, length = np.unique(labels[labels >= 0], return_counts=True)
    ta, tb = np.searchsorted(ids, labels[a]), np.searchsorted(ids, labels[b])
    shorter = np.where(length[ta] < length[tb], ta, tb)
    longer = np.where(length[ta] < length[tb], tb, ta)
    tie = length[ta] == length[tb]
    shorter, longer = shorter[~tie], longer[~tie]  # equal lengths: neither is the copy
    pairs, frames_on = np.unique(np.column_stack([shorter, longer]), axis=0, return_counts=True)
    copies = pairs[frames_on > share * length[pairs[:, 0]], 0]
    labels[np.isin(labels, ids[copies])] = -1
    return labels
