"""Tracking off its development data: detector conditions, re-identification across long
gaps, duplicate tracks, the lighter assignment, and the online tracker."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from qvision.boxes import min_cost_assignment
from qvision.errors import ValidationError
from qvision.problems.mot import MOTData, evaluate, track_detections
from qvision.problems.mot.conditions import (
    DEVELOPMENT_MATRIX,
    DetectorConditions,
    clean_walkers,
    degrade,
    random_conditions,
)
from qvision.problems.mot.crossings import crossing_episodes, repair_crossings
from qvision.problems.mot.double_boxes import SHADOW_IOU, SHADOW_SHARE, drop_shadow_tracks
from qvision.problems.mot.features import box_iou
from qvision.problems.mot.online_tracker import OnlineTracker, track_online
from qvision.problems.mot.reidentify import reconnect_fragments

needs_scip = pytest.mark.skipif(__import__("importlib").util.find_spec("pyscipopt") is None,
                                reason="pyscipopt is not installed")
needs_trackeval = pytest.mark.skipif(__import__("importlib").util.find_spec("trackeval") is None,
                                     reason="trackeval is not installed")


def _key(data):
    return {(int(f), int(i)): b for f, i, b in zip(data.frames, data.ids, data.boxes)}


# -- detector conditions ------------------------------------------------------------------

def test_independent_misses_and_confidence_models():
    gt = clean_walkers(1, people=12)
    base = DetectorConditions(miss_rate=0.3, false_positive_rate=0.0, jitter=0.0)
    dets = degrade(gt, base, seed=0, keep_ids=True)
    assert 0.25 < 1 - len(dets) / len(gt) < 0.35
    truth = _key(gt)
    assert all(np.allclose(box, truth[k]) for k, box in _key(dets).items())  # no jitter: exact boxes
    for conditions, check in (
            (DetectorConditions(confidence="constant", constant_value=0.5), lambda c, fp: np.all(c == 0.5)),
            (DetectorConditions(confidence="missing"), lambda c, fp: np.all(c == -1)),
            (DetectorConditions(confidence="informative", false_positive_rate=0.2),
             lambda c, fp: c[~fp].mean() > c[fp].mean() + 0.2),
            (DetectorConditions(confidence="miscalibrated", false_positive_rate=0.2),
             lambda c, fp: c[fp].mean() >= c[~fp].mean())):
        made = degrade(gt, conditions, seed=1, keep_ids=True)
        assert check(made.conf, made.ids < 0), conditions


def test_bursts_remove_runs_of_frames():
    """With bursts only, every person's missed frames inside their track come in runs no
    shorter than the shortest burst (or end at the track's ends)."""
    gt = clean_walkers(2, people=8)
    conditions = DetectorConditions(miss="bursts", bursts=4.0, burst_length=(5, 12),
                                    false_positive_rate=0.0, jitter=0.0)
    dets = degrade(gt, conditions, seed=3, keep_ids=True)
    assert len(dets) < len(gt)
    for person in np.unique(gt.ids):
        present = gt.frames[gt.ids == person]
        seen = set(dets.frames[dets.ids == person].tolist())
        missed = [f for f in present if f not in seen]
        runs, start = [], None
        for f in range(present.min(), present.max() + 2):
            if f in missed and start is None:
                start = f
            if f not in missed and start is not None:
                runs.append((start, f - 1))
                start = None
        inner = [(a, b) for a, b in runs if a > present.min() and b < present.max()]
        assert all(b - a + 1 >= 5 for a, b in inner)


def test_false_positives_lie_where_asked():
    gt = clean_walkers(3, people=10)
    near = degrade(gt, DetectorConditions(false_positives="near", false_positive_rate=0.3,
                                          miss_rate=0.0, jitter=0.0), seed=4, keep_ids=True)
    fp = near.subset(near.ids < 0)
    assert 0.2 * len(gt) < len(fp) < 0.4 * len(gt)
    for f, box in zip(fp.frames, fp.boxes):  # a person of that frame within 0.4-1.6 widths
        here = gt.boxes[gt.frames == f]
        centre = box[:2] + box[2:] / 2
        people = here[:, :2] + here[:, 2:] / 2
        distance = np.abs(people[:, 0] - centre[0]) / here[:, 2]
        assert ((distance > 0.45) & (distance < 1.7)).any()
    doubles = degrade(gt, DetectorConditions(false_positives="duplicates", false_positive_rate=0.3,
                                             miss_rate=0.0, jitter=0.0), seed=5, keep_ids=True)
    for f, box in zip(doubles.frames[doubles.ids < 0], doubles.boxes[doubles.ids < 0]):
        overlap = box_iou(box[None], gt.boxes[gt.frames == f]).max()
        assert 0.3 < overlap < 0.8


def test_size_bias_and_occlusion():
    gt = clean_walkers(4, people=15)
    big = degrade(gt, DetectorConditions(size_bias=0.2, miss_rate=0.0, false_positive_rate=0.0, jitter=0.0),
                  seed=0, keep_ids=True)
    np.testing.assert_allclose(big.boxes[:, 2:], gt.boxes[:, 2:] * 1.2)
    np.testing.assert_allclose(big.boxes[:, :2] + big.boxes[:, 2:] / 2, gt.boxes[:, :2] + gt.boxes[:, 2:] / 2)
    hidden = degrade(gt, DetectorConditions(occlusion=0.5, miss_rate=0.0, false_positive_rate=0.0, jitter=0.0),
                     seed=0, keep_ids=True)
    assert len(hidden) < len(gt)
    for f, i, box in zip(hidden.frames, hidden.ids, hidden.boxes):  # checked pair by pair
        others = gt.boxes[(gt.frames == f) & (gt.ids != i)]
        nearer = others[others[:, 1] + others[:, 3] > box[1] + box[3]]
        lo = np.maximum(nearer[:, :2], box[:2])
        hi = np.minimum(nearer[:, :2] + nearer[:, 2:], box[:2] + box[2:])
        assert np.all(np.prod(np.clip(hi - lo, 0, None), axis=1) <= 0.5 * box[2] * box[3] + 1e-9)


def test_conditions_are_validated_and_seeded():
    for bad in ({"miss": "sometimes"}, {"miss_rate": 1.5}, {"confidence": "high"},
                {"false_positives": "anywhere"}, {"jitter": float("nan")}, {"burst_length": (5, 2)},
                {"occlusion": 2.0}):
        with pytest.raises(ValidationError):
            DetectorConditions(**bad)
    with pytest.raises(ValidationError, match="conditions"):
        degrade(clean_walkers(0), {"miss_rate": 0.1})
    gt = clean_walkers(5)
    drawn = random_conditions(np.random.default_rng(7))
    a, b = degrade(gt, drawn, seed=9), degrade(gt, drawn, seed=9)
    np.testing.assert_array_equal(a.boxes, b.boxes)
    assert set(DEVELOPMENT_MATRIX) >= {"base", "bursts", "confidence constant 0.5", "FP duplicates 15%"}


# -- re-identification, duplicates, assignment ---------------------------------------------

def _walker(frames, x0, vx, y=100.0, h=80.0):
    frames = np.asarray(frames)
    return np.column_stack([x0 + vx * frames, np.full(len(frames), y), np.full(len(frames), h / 2.5),
                            np.full(len(frames), h)])


def test_fragments_join_along_their_motion_and_only_there():
    """A walker seen in three stretches (gaps of 21 and 26 frames) becomes one track; a
    second walker's fragment that does not continue anyone's motion stays apart; a gap
    within ``min_gap`` is left alone."""
    f1, f2, f3 = np.arange(0, 15), np.arange(35, 50), np.arange(75, 90)
    other = np.arange(40, 60)
    frames = np.concatenate([f1, f2, f3, other])
    boxes = np.vstack([_walker(f1, 10, 3), _walker(f2, 10, 3), _walker(f3, 10, 3),
                       _walker(other, 600, -1, y=300)])
    labels = np.concatenate([np.full(15, 0), np.full(15, 1), np.full(15, 2), np.full(20, 3)])
    order = np.argsort(frames, kind="stable")
    out = reconnect_fragments(labels[order], frames[order], boxes[order], min_gap=3)
    walker = out[labels[order] < 3]
    assert len(set(walker.tolist())) == 1 and len(set(out.tolist())) == 2
    # gaps of 21 and 26 frames: with min_gap 22 only the second is bridged
    kept = reconnect_fragments(labels[order], frames[order], boxes[order], min_gap=22)
    assert len(set(kept[labels[order] < 3].tolist())) == 2
    assert len(set(reconnect_fragments(labels[order], frames[order], boxes[order], horizon=10).tolist())) == 4


def test_a_person_leaving_is_not_joined_to_someone_arriving_elsewhere():
    first, second = np.arange(0, 20), np.arange(40, 60)
    frames = np.concatenate([first, second])
    boxes = np.vstack([_walker(first, 10, 3), _walker(second, 400, 3)])  # 330 px off the prediction
    labels = np.r_[np.zeros(20, int), np.ones(20, int)]
    assert set(reconnect_fragments(labels, frames, boxes, min_gap=3).tolist()) == {0, 1}


def test_who_walks_out_of_the_frame_is_not_joined_to_who_comes_in():
    """A person leaves through the right edge and a fragment appears there 7 frames later
    where the motion leads: within the tolerance, but who walked out is gone. The same two
    fragments in a wider frame (nobody at its edge) are joined: the rule is the edge's."""
    out_frames, in_frames = np.arange(0, 20), np.arange(26, 46)
    frames = np.r_[out_frames, in_frames, 0, 0]
    leaving = _walker(out_frames, 562, 2)                       # right edge 632 at frame 19
    arriving = _walker(in_frames, 606 - 0.3 * 26, 0.3)
    boxes = np.vstack([leaving, arriving, [[0.0, 300, 40, 100], [600, 300, 40, 100]]])  # the frame
    labels = np.r_[np.zeros(20, int), np.ones(20, int), -1, -1]
    order = np.argsort(frames, kind="stable")
    kept = reconnect_fragments(labels[order], frames[order], boxes[order], min_gap=3)
    assert set(kept[labels[order] >= 0].tolist()) == {0, 1}
    boxes[-1, 0] = 900
    joined = reconnect_fragments(labels[order], frames[order], boxes[order], min_gap=3)
    assert set(joined[labels[order] >= 0].tolist()) == {0}


def _crossing(swap_at: int | None = 15):
    """Two walkers crossing around frame 15 (opposite directions, equal sizes), labelled
    swapped from ``swap_at`` on: frames, boxes, true labels, given labels."""
    t = np.arange(31)
    frames = np.repeat(t, 2)
    boxes = np.empty((62, 4))
    boxes[0::2], boxes[1::2] = _walker(t, 100, 4), _walker(t, 222, -4)
    truth = np.tile([0, 1], 31)
    given = truth if swap_at is None else np.where(frames >= swap_at, 1 - truth, truth)
    return frames, boxes, truth, given


def test_a_swap_at_a_crossing_is_undone_by_the_motion_either_side():
    frames, boxes, truth, given = _crossing()
    episodes = crossing_episodes(given, frames, boxes)
    assert len(episodes) == 1 and episodes[0, 2] < 15 < episodes[0, 3]   # the overlap is found
    assert (repair_crossings(given, frames, boxes) == truth).all()
    # a right answer stays right, and so does a swap the motion cannot see (no crossing)
    assert (repair_crossings(truth, frames, boxes) == truth).all()
    far = boxes.copy()
    far[1::2, 1] += 300
    assert (repair_crossings(given, frames, far) == given).all()


def _stepping_out(reverse: bool = False):
    """A person standing (0.5 px a frame) and another who steps out from behind them at
    frame 10 and walks off at 4 px a frame; labelled swapped from frame 16, while their
    boxes still overlap. ``reverse`` plays it backwards: someone walks up and disappears
    behind the standing person. Frames, boxes, true labels, given labels."""
    t = np.arange(10, 40)
    standing, walking = _walker(np.arange(40), 500, -0.5, h=170), _walker(t - 10, 480, 4, y=104, h=170)
    frames = np.concatenate([np.arange(40), t])
    boxes = np.vstack([standing, walking])
    truth = np.r_[np.zeros(40, int), np.ones(len(t), int)]
    if reverse:
        frames = 39 - frames
    given = np.where(frames >= 16, 1 - truth, truth) if not reverse else np.where(frames > 23, 1 - truth, truth)
    return frames, boxes, truth, given


def test_a_swap_with_someone_stepping_out_from_behind_is_undone():
    """The one track that has motion on both sides of the overlap decides, when the other
    track starts (or ends) inside it: a standing person's track must not walk off."""
    for reverse in (False, True):
        frames, boxes, truth, given = _stepping_out(reverse)
        episodes = crossing_episodes(given, frames, boxes)
        assert len(episodes) == 1
        born = frames[truth == 1].max() if reverse else frames[truth == 1].min()
        assert episodes[0, 2] <= born <= episodes[0, 3]          # the walker's track starts (ends) inside
        assert (given != truth).any()
        assert (repair_crossings(given, frames, boxes) == truth).all()
        assert (repair_crossings(truth, frames, boxes) == truth).all()


def test_friends_whose_walk_together_ends_for_one_keep_their_labels():
    """Two friends side by side (a fifth of a box height apart, one pace, 4 % jitter)
    overlap for their whole walk; one of them is not seen after frame 60, the other walks
    on to frame 80. Only a line fitted on one side could say who goes on, across 60
    frames; no line carries so far, so the labels stay as given on every seed (with
    one-sided decisions over any length at the two-sided margin, 2 of these 200 swapped)."""
    t = np.arange(80)
    frames = np.concatenate([t, t[:61]])
    truth = np.r_[np.zeros(80, int), np.ones(61, int)]
    for seed in range(200):
        rng = np.random.default_rng(seed)
        boxes = np.vstack([_walker(t, 100, 1.5, h=150), _walker(t[:61], 130, 1.5, y=103, h=150)])
        boxes += rng.normal(0, 0.04 * 150, boxes.shape) * [1, 1, 0.4, 1]
        assert (repair_crossings(truth, frames, boxes) == truth).all(), seed


def test_slow_walkers_crossing_under_box_jitter_get_their_identities_back():
    """Two slow walkers (3 and 1.5 px a frame, boxes 180 px high with 3 % jitter) cross
    and the labels swap after it. The motion either side is known well enough only from
    every box around the crossing: a line through the last 8 repaired 20 of these 40
    seeded cases, every box of 24 frames 33."""
    n, h = 60, 180.0
    t = np.arange(n)
    frames = np.repeat(t, 2)
    truth = np.tile([0, 1], n)
    given = np.where(frames >= n // 2 + 2, 1 - truth, truth)
    repaired = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        boxes = np.empty((2 * n, 4))
        boxes[0::2] = _walker(t, 140, 3.0, y=300, h=h)
        boxes[1::2] = _walker(t, 140 + 2.25 * n, -1.5, y=300, h=h)
        boxes += rng.normal(0, 0.03 * h, boxes.shape) * [1, 1, 0.4, 1]
        repaired += (repair_crossings(given, frames, boxes) == truth).mean() > 0.95
    assert repaired >= 30


def test_a_walker_overtaking_another_gets_their_identities_back():
    """One walker (2.3 px a frame) overtakes another going the same way (1.2 px a frame,
    boxes 150 px high with 4 % jitter); their boxes overlap for about 60 frames and the
    labels swap in the middle. After so long both positions fit either pairing nearly
    alike; the walkers' paces do not. Positions alone repaired 28 of these 40 seeded
    cases, positions and paces 36."""
    n, h = 140, 150.0
    t = np.arange(n)
    frames = np.repeat(t, 2)
    truth = np.tile([0, 1], n)
    given = np.where(frames >= 70, 1 - truth, truth)
    repaired = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        boxes = np.empty((2 * n, 4))
        boxes[0::2] = _walker(t, 400 + 70 * 1.1, -2.3, y=250, h=h)   # level with the other at frame 70
        boxes[1::2] = _walker(t, 400, -1.2, y=258, h=h)
        boxes += rng.normal(0, 0.04 * h, boxes.shape) * [1, 1, 0.4, 1]
        repaired += (repair_crossings(given, frames, boxes) == truth).mean() > 0.95
    assert repaired >= 33


def test_people_walking_together_are_left_as_labelled():
    """Two people side by side with the same motion fit either pairing: no exchange,
    whichever way the problem labelled them."""
    t = np.arange(40)
    frames = np.repeat(t, 2)
    boxes = np.empty((80, 4))
    boxes[0::2], boxes[1::2] = _walker(t, 100, 3), _walker(t, 112, 3, y=104)
    for labels in (np.tile([0, 1], 40), np.where(frames >= 20, np.tile([1, 0], 40), np.tile([0, 1], 40))):
        assert (repair_crossings(labels, frames, boxes) == labels).all()


def test_a_double_track_is_dropped_and_a_crossing_kept():
    frames = np.repeat(np.arange(30), 2)
    person = _walker(np.arange(30), 10, 3)
    double = person + [4, 3, 0, 0]
    crossing = _walker(np.arange(30), 100, -3)   # meets the person around frame 15
    boxes = np.empty((60, 4))
    boxes[0::2], boxes[1::2] = person, crossing
    labels = np.tile([0, 1], 30)
    assert set(drop_shadow_tracks(labels, frames, boxes).tolist()) == {0, 1}
    boxes[1::2] = double
    labels[1::2][:5] = -1  # the double starts later (a shorter track)
    assert set(drop_shadow_tracks(labels, frames, boxes).tolist()) == {0, -1}


def test_a_friend_walking_beside_is_kept_and_a_scattered_double_dropped():
    """Two tracks overlapping (IoU about 0.45) in every frame they share, the shorter one
    with misses: a person keeping 0.4 box widths to one side is a friend and stays; boxes
    scattered about the person (as a detector's double box) make a double, dropped."""
    rng = np.random.default_rng(5)
    t = np.arange(80)
    person = _walker(t, 100, 2)
    width = person[0, 2]
    seen = rng.random(80) > 0.1                # the shorter track misses a tenth of its boxes
    frames = np.r_[t, t[seen]]
    labels = np.r_[np.zeros(80, int), np.ones(seen.sum(), int)]
    friend = person[seen] + [0.4 * width, 0, 0, 0]
    double = person[seen] + np.column_stack([rng.uniform(-0.25, 0.25, seen.sum()) * width,
                                             np.zeros((seen.sum(), 3))])
    for other, kept in ((friend, {0, 1}), (double, {0, -1})):
        boxes = np.vstack([person, other])
        assert (box_iou(boxes[80:], person[seen]) > SHADOW_IOU).mean() > SHADOW_SHARE
        assert set(drop_shadow_tracks(labels, frames, boxes).tolist()) == kept


def test_assignment_matches_scipy():
    rng = np.random.default_rng(0)
    for trial in range(200):
        n, m = rng.integers(1, 10, 2)
        cost = rng.normal(size=(n, m)) if trial % 2 else rng.integers(0, 3, (n, m)).astype(float)
        rows, cols = min_cost_assignment(cost)
        r, c = linear_sum_assignment(cost)
        assert np.isclose(cost[rows, cols].sum(), cost[r, c].sum())
        assert len(rows) == min(n, m) and len(set(cols.tolist())) == len(cols)
    with pytest.raises(ValueError):
        min_cost_assignment([[np.nan]])


# -- the tracker off its development data -----------------------------------------------

@needs_scip
def test_tracks_do_not_depend_on_what_the_confidences_say():
    gt = clean_walkers(6, people=8, frames=60)
    dets = degrade(gt, DetectorConditions(false_positive_rate=0.1), seed=2)
    labels = []
    for conf in (np.full(len(dets), 1.0), np.full(len(dets), 0.5), np.full(len(dets), -1.0)):
        data = MOTData(dets.frames, dets.ids, dets.boxes, conf)
        labels.append(track_detections(data, workers=0, progress=False).labels)
    np.testing.assert_array_equal(labels[0], labels[1])
    np.testing.assert_array_equal(labels[0], labels[2])


@needs_scip
@needs_trackeval
def test_a_person_missed_for_long_keeps_one_id():
    """Occlusion bursts of 15-25 frames: one id per person far more often than without
    re-identification (independent count of ids per person from the ground truth)."""
    gt = clean_walkers(8, people=6, frames=120)
    dets = degrade(gt, DetectorConditions(miss="bursts", bursts=2.0, burst_length=(15, 25),
                                          false_positive_rate=0.0, jitter=0.03), seed=1, keep_ids=True)
    plain = MOTData(dets.frames, np.full(len(dets), -1), dets.boxes, dets.conf)
    with_reid = track_detections(plain, workers=0, progress=False)
    without = track_detections(plain, workers=0, progress=False, reconnect=False)
    assert evaluate(gt, with_reid.result)["IDF1"] > evaluate(gt, without.result)["IDF1"] + 0.05

    def ids_per_person(labels):
        return np.mean([len(set(labels[(dets.ids == p) & (labels >= 0)].tolist())) for p in np.unique(dets.ids)])

    assert ids_per_person(with_reid.labels) < ids_per_person(without.labels)


@needs_scip
def test_the_default_horizon_follows_the_miss_rate(monkeypatch):
    """Under 40 % independent misses re-identification looks back 30 frames, under 5 % 40,
    and a horizon that is given is used as given (read off what each run passes on)."""
    import qvision.problems.mot.stages as stages
    from qvision.problems.mot.config import (
        AUTO_MOTION_MISSED,
        DEFAULT_HORIZON,
        HIGH_MISS_HORIZON,
    )
    from qvision.problems.mot.motion import missed_share, motion_tracker

    passed, real = [], stages.reconnect_fragments
    monkeypatch.setattr(stages, "reconnect_fragments",
                        lambda *args, **kwargs: passed.append(kwargs["horizon"]) or real(*args, **kwargs))
    gt = clean_walkers(6, people=8, frames=60)
    for rate, expected in ((0.4, HIGH_MISS_HORIZON), (0.05, DEFAULT_HORIZON)):
        dets = degrade(gt, DetectorConditions(miss_rate=rate, false_positive_rate=0.0), seed=4)
        assert (missed_share(motion_tracker(dets), dets.frames) > AUTO_MOTION_MISSED) == (rate == 0.4)
        track_detections(dets, workers=0, progress=False)
        assert passed[-1] == expected
    track_detections(dets, workers=0, progress=False, horizon=12)
    assert passed[-1] == 12
    with pytest.raises(ValidationError, match="horizon"):
        track_detections(dets, workers=0, progress=False, horizon="soon")


# -- online --------------------------------------------------------------------------------

@pytest.mark.slow
@needs_scip
@needs_trackeval
def test_online_gives_frames_out_with_the_latency_and_keeps_ids():
    gt = clean_walkers(9, people=8, frames=90)
    dets = degrade(gt, DetectorConditions(miss_rate=0.15), seed=2)
    latency = 12
    tracker = OnlineTracker(latency)
    given: dict[tuple, int] = {}
    lo, hi = dets.frame_range
    for frame in range(lo, hi + 1):
        here = dets.frames == frame
        out = tracker.update(frame, dets.boxes[here], dets.conf[here])
        if frame - latency >= lo:
            assert set(out.frames.tolist()) <= {frame - latency}
        else:
            assert len(out) == 0
        for f, i, box in zip(out.frames, out.ids, out.boxes):
            given[(int(f), tuple(np.round(box, 6)))] = int(i)
    rest = tracker.finish()
    assert set(rest.frames.tolist()) <= set(range(hi - latency + 1, hi + 1))
    streamed = track_online(dets, latency)
    offline = track_detections(dets, workers=0, progress=False).result
    assert evaluate(gt, streamed)["IDF1"] > evaluate(gt, offline)["IDF1"] - 0.03
    assert tracker.solves < (hi - lo + 1)  # solved every latency // 3 frames, not every frame


def test_online_refuses_bad_input():
    with pytest.raises(ValidationError, match="latency"):
        OnlineTracker(-1)
    with pytest.raises(ValidationError, match="refresh"):
        OnlineTracker(5, refresh=9)
    tracker = OnlineTracker(5)
    tracker.update(3, [[0, 0, 10, 20]])
    with pytest.raises(ValidationError, match="frame"):
        tracker.update(3, [[0, 0, 10, 20]])
    with pytest.raises(ValidationError, match="boxes"):
        tracker.update(4, [[0, 0, np.nan, 20]])
    with pytest.raises(ValidationError, match="conf"):
        tracker.update(4, [[0, 0, 10, 20]], conf=[0.5, 0.5])
    assert len(OnlineTracker(3).finish()) == 0


@pytest.mark.slow
@needs_scip
def test_cli_online_and_its_errors(tmp_path):
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", *args],  # noqa: E731
                                       capture_output=True, text=True, timeout=600)
    seq = tmp_path / "TUD-Campus"
    assert run("sample", "TUD-Campus", "--out", str(seq)).returncode == 0
    done = run("track", str(seq), "--online", "15", "--out", str(tmp_path / "t.txt"))
    assert done.returncode == 0, done.stderr
    assert "online, latency 15" in done.stdout and (tmp_path / "t.txt").exists()
    for args in (["--online", "-1"], ["--online", "x"], ["--horizon", "0"], ["--online", "5", "--baseline", "motion"]):
        bad = run("track", str(seq), *args)
        assert bad.returncode == 2 and "Traceback" not in bad.stderr, args
        assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr


def test_pavement_walkers_keep_to_their_lines_and_walk_both_ways():
    """``paths``: feet stay near a few horizontal lines, and people pass each other head on."""
    from qvision.problems.mot.walkers import walker_sequence

    gt = clean_walkers(5, frames=120, people=12, speed=0.005, paths=2)
    feet = gt.boxes[:, 1] + gt.boxes[:, 3]
    # two lines: every foot within 5 % of the frame height of one of two clusters
    sorted_feet = np.sort(feet)
    split = np.argmax(np.diff(sorted_feet))
    for cluster in (sorted_feet[:split + 1], sorted_feet[split + 1:]):
        assert cluster.max() - cluster.min() < 0.1 * 480
    direction = []
    for person in np.unique(gt.ids):
        x = gt.boxes[gt.ids == person, 0]
        if len(x) > 10:
            direction.append(np.sign(x[-1] - x[0]))
    assert {-1.0, 1.0} <= set(direction)
    with pytest.raises(ValidationError, match="paths"):
        walker_sequence(paths=-1)


def test_walkers_in_groups_walk_side_by_side_and_never_on_one_spot():
    """``groups``: some people share another's entry, lifetime and velocity and walk a
    step of 0.4-0.9 box widths beside them, so their boxes overlap for as long as both are
    seen; a run of companions walks in a row, never two on one spot; without groups the
    random stream (and so every earlier sequence) is untouched."""
    from qvision.problems.mot.features import box_iou
    from qvision.problems.mot.walkers import walker_sequence

    gt = clean_walkers(11, people=14, groups=0.4)
    tracks = {p: (gt.frames[gt.ids == p], gt.boxes[gt.ids == p]) for p in np.unique(gt.ids)}
    companions = 0
    for p, (frames, boxes) in tracks.items():
        for q, (other_frames, other_boxes) in tracks.items():
            common, i, j = np.intersect1d(frames, other_frames, return_indices=True)
            if q <= p or len(common) < 10:
                continue
            offset = (boxes[i, 0] + boxes[i, 2] / 2 - other_boxes[j, 0] - other_boxes[j, 2] / 2) / other_boxes[j, 2]
            assert np.abs(offset).mean() > 0.2 or box_iou(boxes[i], other_boxes[j]).mean() < 0.3, (p, q)
            if box_iou(boxes[i], other_boxes[j]).min() > 0:  # overlapping in every shared frame
                companions += 1
                assert frames[0] == other_frames[0]  # same entry (one may walk out of the image first)
    assert companions >= 3
    plain = walker_sequence(seed=3)
    np.testing.assert_array_equal(walker_sequence(seed=3, groups=0.0).boxes, plain.boxes)
    with pytest.raises(ValidationError, match="groups"):
        walker_sequence(groups=1.5)


def test_a_track_that_hops_to_another_person_is_cut_there():
    """Walker A goes left and is hidden from frame 20; walker B, coming the other way,
    was first seen at frames 5-14 and is then missed until frame 20, where A's track
    takes B's boxes. The cut lands on the hop, and re-identification gives B's boxes
    back to B's earlier fragment."""
    from qvision.problems.mot.velocity_jumps import split_identity_hops

    t = np.arange(40)
    a_frames, b_early, b_late = t[:20], t[5:15], t[20:]
    boxes = np.vstack([_walker(a_frames, 300, -4), _walker(b_early, 120, 4), _walker(b_late, 120, 4)])
    frames = np.r_[a_frames, b_early, b_late]
    hopped = np.r_[np.zeros(20, int), np.ones(10, int), np.zeros(20, int)]   # A's track runs on into B
    order = np.argsort(frames, kind="stable")
    frames, boxes, hopped = frames[order], boxes[order], hopped[order]
    person = np.r_[np.zeros(20, int), np.ones(30, int)][order]
    cut = split_identity_hops(hopped, frames, boxes)
    assert len(set(cut[person == 0].tolist())) == 1                  # A keeps one track ...
    assert set(cut[person == 0].tolist()).isdisjoint(cut[(person == 1) & (frames >= 20)].tolist())
    joined = reconnect_fragments(cut, frames, boxes, min_gap=3)
    assert len(set(joined.tolist())) == 2 and (joined[person == 1] == joined[person == 1][0]).all()


@pytest.mark.parametrize("seed", range(5))
def test_one_walker_is_never_cut_for_jitter_or_a_slow_turn(seed):
    """10 % box jitter (the matrix's worst) and a turn over 30 frames stay one track."""
    from qvision.problems.mot.velocity_jumps import split_identity_hops

    rng = np.random.default_rng(seed)
    t = np.arange(80)
    vx = np.where(t < 30, 4.0, np.where(t < 60, 4.0 - 8.0 * (t - 30) / 30, -4.0))   # turns round
    boxes = _walker(t, 100, 0)
    boxes[:, 0] += np.cumsum(vx)
    boxes += rng.normal(0, 0.1, boxes.shape) * np.tile(boxes[:, 2:], 2)
    keep = rng.random(80) > 0.3    # and 30 % missed
    assert set(split_identity_hops(np.zeros(keep.sum(), int), t[keep], boxes[keep]).tolist()) == {0}


# -- smoothing boxes over time ------------------------------------------------------------

def _line_fit_at(frames, values, at, half_window):
    """The least-squares line through (frames, values) within half_window of ``at``, by
    numpy's own polynomial fit: the reference for the cumulative-sum windows."""
    near = np.abs(frames - at) <= half_window
    if near.sum() < 2 or np.ptp(frames[near]) == 0:
        return values[near].mean(axis=0)
    return np.array([np.polyval(np.polyfit(frames[near], column, 1), at) for column in values[near].T])


def test_smoothed_boxes_are_each_window_s_least_squares_line():
    from qvision.problems.mot.smoothing import smooth_tracks

    rng = np.random.default_rng(0)
    frames = np.r_[np.sort(rng.choice(60, 40, replace=False)), np.sort(rng.choice(60, 25, replace=False))]
    ids = np.r_[np.full(40, 3), np.full(25, 7)]
    boxes = np.vstack([_walker(frames[:40], 100, 3), _walker(frames[40:], 400, -2)])
    boxes += rng.normal(0, 4, boxes.shape)
    tracks = MOTData(frames, ids, boxes, rng.random(65))
    smoothed = smooth_tracks(tracks, 4)
    assert sorted(zip(smoothed.frames.tolist(), smoothed.ids.tolist())) == sorted(zip(frames.tolist(), ids.tolist()))
    for f, i, box, conf in zip(smoothed.frames, smoothed.ids, smoothed.boxes, smoothed.conf):
        own = ids == i
        np.testing.assert_allclose(box, _line_fit_at(frames[own], boxes[own], f, 4), atol=1e-6)
        assert conf == tracks.conf[own & (frames == f)][0]     # confidences travel with their box


def test_smoothing_brings_jittered_boxes_closer_and_leaves_a_steady_walk_alone():
    from qvision.problems.mot.features import box_iou as iou
    from qvision.problems.mot.smoothing import smooth_tracks

    t = np.arange(100)
    truth = _walker(t, 50, 3)
    exact = smooth_tracks(MOTData(t, np.ones(100, int), truth, np.ones(100)), 4)
    np.testing.assert_allclose(exact.boxes, truth, atol=1e-6)        # constant velocity is kept
    rng = np.random.default_rng(1)
    noisy = truth + rng.normal(0, 0.1, truth.shape) * np.tile(truth[:, 2:], 2)
    smoothed = smooth_tracks(MOTData(t, np.ones(100, int), noisy, np.ones(100)), 4)
    before, after = iou(noisy, truth), iou(smoothed.boxes, truth)      # box by box
    assert after.mean() > before.mean() + 0.05 and (after >= 0.5).mean() > (before >= 0.5).mean()
    assert smooth_tracks(MOTData(t, np.ones(100, int), noisy, np.ones(100)), 0).boxes.tolist() == noisy.tolist()


@pytest.mark.slow
def test_smoothing_is_refused_with_a_bad_window(tmp_path):
    from qvision.problems.mot.smoothing import smooth_tracks

    tracks = MOTData(np.arange(5), np.ones(5, int), _walker(np.arange(5), 0, 1), np.ones(5))
    for bad in (-1, 1.5, "x", None, float("nan")):
        with pytest.raises(ValidationError, match="half_window"):
            smooth_tracks(tracks, bad)
        with pytest.raises(ValidationError, match="smooth"):
            track_detections(tracks, smooth=bad, workers=0, progress=False)
    empty = smooth_tracks(MOTData(np.zeros(0, int), np.zeros(0, int), np.zeros((0, 4)), np.zeros(0)), 3)
    assert len(empty) == 0
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", *args],  # noqa: E731
                                       capture_output=True, text=True, timeout=600)
    seq = tmp_path / "TUD-Campus"
    assert run("sample", "TUD-Campus", "--out", str(seq)).returncode == 0
    for args in (["--smooth", "-1"], ["--smooth", "x"], ["--smooth", "2.5"]):
        bad = run("track", str(seq), *args)
        assert bad.returncode == 2 and "Traceback" not in bad.stderr, args
        assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr


# -- a detector's double boxes at a track's ends -------------------------------------------

def _shadow_ends_by_loops(labels, frames, boxes, longest):
    """trim_shadow_ends written as plain loops over tracks and their boxes (the reference)."""
    from qvision.problems.mot.features import box_iou as iou

    out = labels.copy()
    ids = [t for t in np.unique(labels) if t >= 0]
    size = {t: int((labels == t).sum()) for t in ids}
    rank = {}  # box -> how many boxes of its track lie between it and the nearer end
    for t in ids:
        rows = sorted(np.flatnonzero(labels == t), key=lambda i: frames[i])
        for k, i in enumerate(rows):
            rank[i] = min(k, len(rows) - 1 - k)
    def on_longer(i):
        others = np.flatnonzero((frames == frames[i]) & (labels >= 0) & (labels != labels[i]))
        return any(size[labels[j]] > size[labels[i]] and rank[j] < longest and iou(boxes[i], boxes[j]) > 0.3
                   for j in others)
    for t in ids:
        rows = sorted(np.flatnonzero(labels == t), key=lambda i: frames[i])
        for run in (rows, rows[::-1]):
            k = 0
            while k < len(run) and on_longer(run[k]):
                k += 1
            if 0 < k <= longest and k < len(run):
                out[run[:k]] = -1
    return out


@pytest.mark.parametrize("seed", range(6))
def test_shadow_ends_match_the_loops(seed):
    from qvision.problems.mot.double_boxes import trim_shadow_ends

    rng = np.random.default_rng(seed)
    frames = np.sort(rng.integers(0, 25, 90))
    boxes = np.column_stack([rng.uniform(0, 120, 90), np.zeros(90), np.full(90, 30.0), np.full(90, 60.0)])
    labels = rng.integers(-1, 6, 90)
    for longest in (1, 3, 5):
        np.testing.assert_array_equal(trim_shadow_ends(labels, frames, boxes, longest=longest),
                                      _shadow_ends_by_loops(labels, frames, boxes, longest))


def test_a_track_that_ends_on_a_double_box_is_rejoined_and_a_crossing_is_not_cut():
    from qvision.problems.mot.double_boxes import trim_shadow_ends
    from qvision.problems.mot.reidentify import DECIDED_GAP

    # the person, seen from frame 10, is missed in frames 28-29; their track then takes the
    # detector's double boxes in frames 30-32, while a new track picks the person up there
    t = np.arange(60)
    person = _walker(t, 50, 3)
    double = person[30:33] + np.array([8.0, 4.0, 0, 0])
    frames = np.r_[t[10:28], t[30:33], t[30:]]
    boxes = np.vstack([person[10:28], double, person[30:]])
    labels = np.r_[np.zeros(21, int), np.ones(30, int)]
    trimmed = trim_shadow_ends(labels, frames, boxes)
    assert (trimmed[18:21] == -1).all() and (trimmed[:18] == 0).all() and (trimmed[21:] == 1).all()
    joined = reconnect_fragments(trimmed, frames, boxes, min_gap=DECIDED_GAP)
    assert len(set(joined[joined >= 0].tolist())) == 1
    assert len(set(reconnect_fragments(labels, frames, boxes, min_gap=DECIDED_GAP).tolist())) == 2  # overlap: no join
    # a person passing in front of another who then vanishes: the passer's boxes are
    # mid-track, so the vanishing one's last boxes are the person's, not doubles
    passer = _walker(t, 20, 4)
    frames, boxes = np.r_[t[:40], t[:33]], np.vstack([passer[:40], person[:33]])
    labels = np.r_[np.zeros(40, int), np.ones(33, int)]
    assert box_iou(passer[28:33], person[28:33]).min() > 0.3
    np.testing.assert_array_equal(trim_shadow_ends(labels, frames, boxes), labels)
    # two people crossing overlap in the middle of both tracks: nothing is cut
    a, b = _walker(t, 50, 3), _walker(t, 230, -3)
    frames, boxes = np.r_[t, t], np.vstack([a, b])
    labels = np.r_[np.zeros(60, int), np.ones(60, int)]
    np.testing.assert_array_equal(trim_shadow_ends(labels, frames, boxes), labels)
    # a short track that sits wholly on a longer one is left for drop_shadow_tracks
    frames, boxes = np.r_[t, t[10:14]], np.vstack([a, a[10:14] + 3])
    labels = np.r_[np.zeros(60, int), np.ones(4, int)]
    np.testing.assert_array_equal(trim_shadow_ends(labels, frames, boxes), labels)


def test_a_track_cut_off_its_last_double_box_joins_the_track_that_took_the_person_on():
    """No missed frame between them: the person's track ends on a double box in the very
    frame where a new track takes them on. Cutting the double leaves a one-frame gap, which
    the problem never decided, so re-identification must be allowed to join it — else the
    cut-off piece waits for someone new who turns up near its end (walkers 7103, 40 %
    misses: that join cost 6.6 IDF1)."""
    from qvision.problems.mot.double_boxes import trim_shadow_ends
    from qvision.problems.mot.reidentify import DECIDED_GAP

    t = np.arange(70)
    person = _walker(t, 200, -1.5)
    double = person[30:31] + np.array([8.0, -12.0, 0, 0])
    newcomer = _walker(t[56:], person[29, 0] - 10, 0.0)      # stands where the person was
    frames = np.r_[t[10:30], t[30:31], t[30:], t[56:]]
    boxes = np.vstack([person[10:30], double, person[30:], newcomer])
    labels = np.r_[np.zeros(21, int), np.ones(40, int), np.full(14, 2)]
    untrimmed = labels
    labels = trim_shadow_ends(untrimmed, frames, boxes)
    assert labels[20] == -1 and (labels[:20] == 0).all()
    joined = reconnect_fragments(labels, frames, boxes, min_gap=DECIDED_GAP, untrimmed=untrimmed)
    assert joined[0] == joined[21] != joined[61]
    # without the cut's record the one-frame gap stays the problem's, and the cut-off
    # piece joins the newcomer
    old = reconnect_fragments(labels, frames, boxes, min_gap=DECIDED_GAP)
    assert old[0] == old[61] != old[21]


def _friends_missed_together(seed: int, leaves: bool = False):
    """Two friends side by side (40 px apart, 1 px a frame, boxes 135 px high with 4 %
    jitter), both unseen in frames 21-25. Frames, boxes, true labels; with ``leaves`` the
    left one is not seen after frame 20 at all."""
    rng = np.random.default_rng(seed)
    t = np.arange(60)
    seen = (t <= 20) | (t >= 26)
    left_t = t[t <= 20] if leaves else t[seen]
    frames = np.r_[left_t, t[seen]]
    boxes = np.vstack([_walker(left_t, 300, 1.0, y=130, h=135), _walker(t[seen], 340, 1.0, y=136, h=135)])
    boxes += rng.normal(0, 0.04 * 135, boxes.shape) * [1, 1, 0.4, 1]
    truth = np.r_[np.zeros(len(left_t), int), np.ones(seen.sum(), int)]
    return frames, boxes, truth


def test_a_continuation_taken_across_a_shared_miss_goes_back_to_the_track_it_was_taken_from():
    """The left friend's track ended at the shared miss (longer than Δf_max); the right
    friend's track ran on along the left one's boxes after it, and the right friend
    started a new track. The left friend's motion leads to the taken boxes, so they go
    back on (nearly) every seed; the right friend's two pieces are left apart, for
    re-identification."""
    from qvision.problems.mot.hand_backs import return_taken_continuations

    back = 0
    for seed in range(50):
        frames, boxes, truth = _friends_missed_together(seed)
        late = frames >= 26
        taken = truth.copy()
        taken[late & (truth == 0)] = 1
        taken[late & (truth == 1)] = 2
        fixed = return_taken_continuations(taken, frames, boxes)
        back += bool((fixed[truth == 0] == 0).all() and (fixed[(truth == 1) & ~late] == 1).all()
                     and (fixed[(truth == 1) & late] == 2).all())
    assert back >= 48


def test_tracks_that_are_right_keep_their_boxes_when_a_friend_leaves():
    """The left friend leaves at frame 20 for good and the right one walks on after the
    shared miss: the right track's own motion leads on, 40 px off the left one's, and
    keeps its boxes on every seed; so do both tracks when both walk on."""
    from qvision.problems.mot.hand_backs import return_taken_continuations

    for seed in range(100):
        for leaves in (True, False):
            frames, boxes, truth = _friends_missed_together(seed, leaves)
            np.testing.assert_array_equal(return_taken_continuations(truth, frames, boxes), truth)


def test_the_pipeline_keeps_friends_apart_across_a_shared_miss():
    """Development crowd 7809 (14 slow walkers, half in groups) under 40 % misses: two
    friends side by side, both unseen for five frames around frame 122; without the
    hand-back one track runs on from one to the other (IDF1 86.5, 4 switches)."""
    from qvision.problems.mot.conditions import clean_walkers

    gt = clean_walkers(7809, people=14, speed=0.003, groups=0.5)
    detections = degrade(gt, DEVELOPMENT_MATRIX["miss 40%"], seed=10 * 7809 + 1)
    on = evaluate(gt, track_detections(detections, workers=0, progress=False).result)
    off = evaluate(gt, track_detections(detections, workers=0, progress=False, takeovers=False).result)
    assert on["IDSW"] < off["IDSW"] and on["IDF1"] > off["IDF1"] + 0.03
