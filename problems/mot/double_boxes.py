"""Tracks that shadow another: a detector that fires twice on one person makes a second,
short track that sits on the first one's boxes frame after frame. Such a track is a false
positive (MOTChallenge counts one box per person), and left in, it takes the person's id
whenever the two swap. A real crossing overlaps two people for a few frames, not for most
of a track's life, so the share of a track's frames spent on another track tells them apart.
Friends walking side by side overlap for most of their lives too, but one keeps to one side
of the other, frame after frame, where a double box scatters about the person's own box.
"""

from __future__ import annotations

import numpy as np

from qvision.boxes import to_cxcywh

from .features import overlapping_track_pairs

__all__ = ["drop_shadow_tracks", "trim_shadow_ends", "SHADOW_IOU", "SHADOW_SHARE", "SHADOW_END",
           "BESIDE_OFFSET", "BESIDE_FRAMES"]

# A box overlapping another track's box of its frame by more than this sits on it.
SHADOW_IOU = 0.3
# A track whose boxes sit on one longer track in more than this share of its frames is a duplicate
# of that track. (measured: docs/guide/defaults.md)
SHADOW_SHARE = 0.8
# A track that sits on another but keeps to one side of it. (measured: docs/guide/defaults.md)
BESIDE_OFFSET = 0.15
BESIDE_FRAMES = 15
# Longest run of boxes at a track's start or end that sits on a longer track's own first or last
# boxes and is cut off as a double box (:func:`trim_shadow_ends`). (measured:
# docs/guide/defaults.md)
SHADOW_END = 5


def drop_shadow_tracks(labels, frames, boxes, *, min_iou: float = SHADOW_IOU,
                       share: float = SHADOW_SHARE) -> np.ndarray:
    """``labels`` with every track that shadows a longer one set to ``-1``: it sits on the
    longer one's boxes (IoU > ``min_iou``) in more than ``share`` of its frames, and not
    steadily to one side of them (:data:`BESIDE_OFFSET`).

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
    a_shorter = length[ta] < length[tb]
    keep = length[ta] != length[tb]  # equal lengths: neither is the copy
    shorter, longer = np.where(a_shorter, ta, tb)[keep], np.where(a_shorter, tb, ta)[keep]
    on_shorter, on_longer = np.where(a_shorter, a, b)[keep], np.where(a_shorter, b, a)[keep]
    pairs, pair, frames_on = np.unique(np.column_stack([shorter, longer]), axis=0,
                                       return_inverse=True, return_counts=True)
    copies = frames_on > share * length[pairs[:, 0]]
    copies &= ~_beside(pair.ravel(), len(pairs), boxes[on_shorter], boxes[on_longer])
    labels[np.isin(labels, ids[pairs[copies, 0]])] = -1
    return labels


def _beside(pair: np.ndarray, count: int, shorter: np.ndarray, longer: np.ndarray) -> np.ndarray:
    """Whether each of ``count`` track pairs keeps to one side: the mean horizontal offset of
    its overlapping boxes (rows of ``shorter`` and ``longer``, pair index ``pair``), in the
    longer one's box widths, is over :data:`BESIDE_OFFSET` and three standard errors, over
    at least :data:`BESIDE_FRAMES` frames."""
    offset = (to_cxcywh(shorter)[:, 0] - to_cxcywh(longer)[:, 0]) / longer[:, 2]
    frames = np.bincount(pair, minlength=count).astype(float)
    seen = np.maximum(frames, 1)
    mean = np.bincount(pair, offset, count) / seen
    spread = np.sqrt(np.maximum(np.bincount(pair, offset ** 2, count) / seen - mean ** 2, 0))
    steady = np.abs(mean) * np.sqrt(frames) > 3 * spread
    return (frames >= BESIDE_FRAMES) & (np.abs(mean) > BESIDE_OFFSET) & steady


def _leading_runs(flag: np.ndarray, track: np.ndarray) -> np.ndarray:
    """Whether each row (tracks contiguous, in frame order) is in the run of ``flag`` rows
    that starts its track."""
    first = np.r_[True, track[1:] != track[:-1]]
    clear = np.cumsum(~flag)                       # unflagged rows up to and including each
    before_track = (clear - ~flag)[first][np.cumsum(first) - 1]
    return flag & (clear == before_track)


def trim_shadow_ends(labels, frames, boxes, *, min_iou: float = SHADOW_IOU,
                     longest: int = SHADOW_END) -> np.ndarray:
    """``labels`` with the first or last boxes of a track set to ``-1`` where up to
    ``longest`` of them in a row sit on (IoU > ``min_iou``) boxes of a longer track that
    are themselves among that track's first or last ``longest``.

    A detector's double box on a person lets two tracks run side by side for a few frames:
    the person's track ends on the double box while a new track takes the person on, or
    a track of double boxes takes the person over. Cutting the doubled ends leaves a short
    gap between the person's two pieces, which re-identification (:mod:`.reidentify`)
    joins by their motion. Of two tracks on each other, the shorter one's boxes are taken
    for the doubles; a track is never cut away whole, and boxes on the middle of another
    track (a person passing in front of one who then vanishes) are left.

    >>> frames = np.r_[np.arange(10), np.arange(8, 20)]   # a track ends on its double box
    >>> boxes = np.array([[2.0 * f, 0, 20, 50] for f in frames])
    >>> boxes[8:10, 0] += 5
    >>> labels = np.r_[np.zeros(10, int), np.ones(12, int)]
    >>> trim_shadow_ends(labels, frames, boxes).tolist() == [0] * 8 + [-1, -1] + [1] * 12
    True
    """
    labels = np.asarray(labels, dtype=np.int64).copy()
    frames = np.asarray(frames, dtype=np.int64)
    a, b = overlapping_track_pairs(labels, frames, np.asarray(boxes, dtype=float), min_iou)
    if not len(a):
        return labels
    ids, length = np.unique(labels[labels >= 0], return_counts=True)
    length_a, length_b = length[np.searchsorted(ids, labels[a])], length[np.searchsorted(ids, labels[b])]
    rows = np.flatnonzero(labels >= 0)
    rows = rows[np.lexsort((frames[rows], labels[rows]))]
    track = labels[rows]
    # how far each box is from its track's nearer end: a double box hands a person over
    # where the other track starts or ends, a person passing in front is mid-track
    first = np.r_[True, track[1:] != track[:-1]]
    from_start = np.arange(len(rows)) - np.flatnonzero(first)[np.cumsum(first) - 1]
    index = np.searchsorted(ids, track)
    to_end = np.zeros(len(labels), dtype=np.int64)
    to_end[rows] = np.minimum(from_start, length[index] - 1 - from_start)
    on_longer = np.zeros(len(labels), dtype=bool)
    on_longer[a[(length_a < length_b) & (to_end[b] < longest)]] = True
    on_longer[b[(length_b < length_a) & (to_end[a] < longest)]] = True
    flag = on_longer[rows]
    lead = _leading_runs(flag, track)
    trail = _leading_runs(flag[::-1], track[::-1])[::-1]
    size = length[index]
    n_lead = np.bincount(index, lead, len(ids))[index]
    n_trail = np.bincount(index, trail, len(ids))[index]
    cut = ((lead & (n_lead <= longest) & (n_lead < size))
           | (trail & (n_trail <= longest) & (n_trail < size)))
    labels[rows[cut]] = -1
    return labels
