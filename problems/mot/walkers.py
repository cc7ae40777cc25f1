"""Synthetic pedestrian sequences with ground truth: people walking at constant velocity
seen by an imperfect detector (occlusions, missed stretches, jitter, false positives).

They are training data for the learned similarities besides TUD-Campus, and test data with
known identities. The camera looks down a street: boxes lower in the image are nearer,
taller, and hide the boxes behind them.
"""

from __future__ import annotations

import numpy as np

from qvision.errors import ValidationError

from .features import box_iou, occluded
from .motchallenge import MOTData

__all__ = ["walker_sequence"]


def walker_sequence(frames: int = 150, people: int = 10, *, width: float = 640.0,
                    height: float = 480.0, speed: float = 0.006, drop_rate: float = 0.1,
                    stretches: float = 1.0, jitter: float = 0.04,
                    false_positives: float = 0.05, occlusion: float = 0.5,
                    depth: float = 0.25, paths: int = 0, groups: float = 0.0,
                    seed: int | None = None) -> MOTData:
    """Detections of ``people`` walkers over ``frames`` frames, with their ids.

    Each person enters at a random frame (a third are there from the start), walks with a
    constant velocity (``speed`` × image width per frame on average, slowly drifting) and
    leaves when out of the image or at the end of a random lifetime. ``depth`` scales the
    vertical part of the velocity (towards or away from the camera); ``paths`` > 0 puts
    everyone on that many lines across the frame, walking either way (a pavement). ``groups``
    is the share of people who walk with the person before them, side by side (a step of
    0.4–0.9 box widths apart, same entry, velocity and lifetime, their own sway): friends
    walking together, whose boxes overlap for as long as both are seen. A box is hidden while
    a nearer box covers more than ``occlusion`` of it. The detector then misses each box
    with ``drop_rate``, misses ``stretches`` runs of 3–15 frames per person on average,
    jitters corners by ``jitter`` × size, and adds ``false_positives`` boxes per true box
    (id −1, lower confidence).

    Returns
    -------
    MOTData
        Rows sorted by frame (first frame 1); ids ``0..people−1`` and ``−1``.
    """
    _check_settings(frames, people, drop_rate, occlusion, groups,
                    speed=speed, stretches=stretches, jitter=jitter, false_positives=false_positives,
                    depth=depth, paths=paths)
    rng = np.random.default_rng(seed)
    t = np.arange(frames)
    enter = np.where(rng.random(people) < 1 / 3, 0, rng.integers(0, frames, people))
    leave = enter + rng.integers(frames // 4 + 1, frames + 1, people)
    start = rng.uniform([0.05 * width, 0.35 * height], [0.95 * width, 0.95 * height], (people, 2))
    velocity = rng.normal(0, 1, (people, 2)) * speed * width * np.array([1.0, depth])
    if paths:
        # a pavement: everyone on one of a few lines across the frame, walking either way,
        # so people of one size pass each other head on (where pair features cannot tell)
        lines = rng.uniform(0.45, 0.95, paths) * height
        start[:, 1] = lines[rng.integers(0, paths, people)] + rng.normal(0, 0.01 * height, people)
        velocity[:, 1] *= 0.1
    _walk_in_groups(rng, groups, enter, leave, velocity, start, height)
    drift = rng.normal(0, 0.02 * speed * width, (people, frames, 2)).cumsum(axis=1)
    steps = np.clip(t[None] - enter[:, None], 0, None)
    feet = start[:, None] + velocity[:, None] * steps[..., None] + drift   # (people, frames, 2)
    # perspective: people lower in the image (larger y) are nearer and taller
    tall = rng.uniform(0.8, 1.2, people)[:, None] * height * (0.1 + 0.35 * feet[..., 1] / height)
    wide = tall * rng.uniform(0.35, 0.45, people)[:, None]
    boxes = np.stack([feet[..., 0] - wide / 2, feet[..., 1] - tall, wide, tall], axis=-1)
    inside = (feet[..., 0] > 0) & (feet[..., 0] < width) & (feet[..., 1] < height * 1.05)
    present = (t[None] >= enter[:, None]) & (t[None] < leave[:, None]) & inside

    seen = present & (rng.random(present.shape) >= drop_rate)
    for person in range(people):  # missed stretches: the detector loses someone for a while
        for _ in range(rng.poisson(stretches)):
            first = rng.integers(0, frames)
            seen[person, first:first + rng.integers(3, 16)] = False
    at, who = np.nonzero(present.T)  # present boxes, frame by frame: occlusion by nearer people
    hidden = occluded(at, boxes[who, at], occlusion)
    seen[who[hidden], at[hidden]] = False

    person, frame = np.nonzero(seen)
    true = boxes[person, frame]
    true = true + rng.normal(0, jitter, true.shape) * np.tile(true[:, 2:], 2)
    true[:, 2:] = np.maximum(true[:, 2:], 1.0)
    n_fp = rng.binomial(len(true), false_positives) if len(true) else 0
    fp_size = true[rng.integers(len(true), size=n_fp), 2:] if n_fp else np.zeros((0, 2))
    fp_corner = rng.uniform(0, 1, (n_fp, 2)) * (np.array([width, height]) - fp_size)
    fp = np.hstack([fp_corner, fp_size])
    # a false positive on top of a real box would be a double detection, not clutter
    if n_fp and len(true):
        fp_frame = rng.integers(0, frames, n_fp)
        same_frame = fp_frame[:, None] == frame[None]
        clash = (box_iou(fp[:, None], true[None]) * same_frame).max(axis=1) > 0.3
        fp, fp_frame = fp[~clash], fp_frame[~clash]
    else:
        fp_frame = np.zeros(0, dtype=np.int64)
    all_frames = np.concatenate([frame, fp_frame]) + 1
    ids = np.concatenate([person, np.full(len(fp), -1)])
    conf = np.concatenate([np.clip(rng.normal(0.85, 0.08, len(true)), 0, 1),
                           np.clip(rng.normal(0.5, 0.15, len(fp)), 0, 1)])
    order = np.argsort(all_frames, kind="stable")
    return MOTData(all_frames[order].astype(np.int64), ids[order].astype(np.int64),
                   np.vstack([true, fp])[order], conf[order])


def _check_settings(frames: int, people: int, drop_rate: float, occlusion: float, groups: float,
                    **non_negative: float) -> None:
    if frames < 1 or people < 0:
        raise ValidationError("frames/people", f"are {frames}/{people}", "use frames >= 1, people >= 0")
    for name, value in (("drop_rate", drop_rate), ("occlusion", occlusion)):
        if not 0 <= value <= 1:
            raise ValidationError(name, f"is {value!r}", "use a share in [0, 1]")
    if min(non_negative.values()) < 0:
        raise ValidationError("/".join(non_negative), "has a negative value", "use values >= 0")
    if not 0 <= groups <= 1:
        raise ValidationError("groups", f"is {groups!r}", "use a share of people in [0, 1]")


def _walk_in_groups(rng, groups: float, enter, leave, velocity, start, height: float) -> None:
    """Person k walks beside person k - 1 (runs of them make groups of 3+), in place; no draw
    without groups, so the sequences of every seed stay what they were before groups existed."""
    people = len(enter)
    follows = np.flatnonzero(rng.random(people) < groups) if groups > 0 else np.zeros(0, dtype=int)
    follows = follows[follows > 0]
    side = rng.choice([-1.0, 1.0], people) if len(follows) else None
    for k in follows:
        enter[k], leave[k], velocity[k] = enter[k - 1], leave[k - 1], velocity[k - 1]
        if k - 1 in follows:
            side[k] = side[k - 1]  # a group of three or more walks in a row, not on one spot
        box_width = 0.4 * height * (0.1 + 0.35 * start[k - 1, 1] / height)  # as drawn below
        start[k] = start[k - 1] + [side[k] * rng.uniform(0.4, 0.9) * box_width,
                                   rng.normal(0, 0.01 * height)]
