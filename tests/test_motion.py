"""The motion part of tracking: the stacked Kalman filter, the motion tracker, velocities,
the predicted-IoU feature, linking across long gaps, and annealers started from a warm start."""

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from qvision.boxes import POSITION_NOISE, VELOCITY_NOISE, BoxKalman, to_cxcywh
from qvision.problems.mot import MOTData, hungarian_tracker, pair_features
from qvision.problems.mot.motion import motion_tracker, track_velocities
from qvision.problems.mot.motion_links import link_tracks


def _walkers(seed=0, frames=40, people=4, speed=12.0, missed=(10, 16)):
    """Constant-velocity boxes; person 0 is unseen for the frames in ``missed``."""
    rng = np.random.default_rng(seed)
    start = np.column_stack([rng.uniform(0, 400, people), rng.uniform(0, 50, people) + 200 * np.arange(people)])
    velocity = np.column_stack([rng.choice([-1, 1], people) * speed, np.zeros(people)])
    rows = []
    for f in range(1, frames + 1):
        for p in range(people):
            if p == 0 and missed[0] <= f < missed[1]:
                continue
            x, y = start[p] + velocity[p] * f
            rows.append((f, p, x, y, 40.0, 100.0))
    a = np.array(rows)
    return MOTData(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:6], np.ones(len(a)))


def test_stacked_kalman_equals_the_textbook_filter():
    """Predict and update of two stacked tracks match F P Fᵀ + Q and the gain P Hᵀ S⁻¹
    written out with full matrices, one track at a time."""
    rng = np.random.default_rng(1)
    boxes = np.abs(rng.normal(50, 10, (2, 4))) + 1
    kalman = BoxKalman()
    kalman.add(boxes)
    means, covs = kalman.mean.copy(), kalman.cov.copy()
    F = np.eye(8)
    F[:4, 4:] = np.eye(4)
    H = np.hstack([np.eye(4), np.zeros((4, 4))])
    measured = boxes + rng.normal(0, 2, boxes.shape)
    kalman.predict()
    kalman.update(np.array([0, 1]), measured)
    for k in range(2):
        h = means[k, 3]
        Q = np.diag([(POSITION_NOISE * h) ** 2] * 4 + [(VELOCITY_NOISE * h) ** 2] * 4)
        m, P = F @ means[k], F @ covs[k] @ F.T + Q
        z = to_cxcywh(measured[k:k + 1])[0]
        R = np.eye(4) * (POSITION_NOISE * z[3]) ** 2
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        np.testing.assert_allclose(kalman.mean[k], m + K @ (z - H @ m), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(kalman.cov[k], (np.eye(8) - K @ H) @ P, rtol=1e-9, atol=1e-9)


def test_motion_tracker_follows_a_fast_walker_through_a_missed_stretch():
    """A person moving 12 px per frame (a 40 px box: no IoU with its box 6 frames earlier) is
    one track for the motion tracker; the IoU Hungarian tracker breaks it."""
    data = _walkers()
    moved = motion_tracker(data, max_age=10)
    assert adjusted_rand_score(data.ids, moved) == 1.0
    assert len(np.unique(hungarian_tracker(data, max_age=10)[data.ids == 0])) > 1
    # a stretch longer than max_age ends the track
    assert len(np.unique(motion_tracker(data, max_age=5)[data.ids == 0])) == 2


def test_velocities_and_the_predicted_iou_feature():
    """Velocities are the neighbours' slope on each track (a loop says the same), and a
    constant-velocity pair is predicted onto itself: predicted IoU 1 while raw IoU is 0."""
    data = _walkers(missed=(0, 0))
    velocity = track_velocities(data, data.ids)
    centre = to_cxcywh(data.boxes)
    for i in range(len(data)):
        same = np.flatnonzero(data.ids == data.ids[i])
        before, after = same[data.frames[same] < data.frames[i]], same[data.frames[same] > data.frames[i]]
        lo = before[np.argmax(data.frames[before])] if len(before) else i
        hi = after[np.argmin(data.frames[after])] if len(after) else i
        expected = (centre[hi] - centre[lo]) / (data.frames[hi] - data.frames[lo])
        np.testing.assert_allclose(velocity[i], expected)
    a = np.flatnonzero((data.ids == 1) & (data.frames == 5))
    b = np.flatnonzero((data.ids == 1) & (data.frames == 9))
    features = pair_features(data, a, b, 10, velocity)
    assert features[0, 0] == 0.0 and features[0, -1] == pytest.approx(1.0)
    # the default velocities come from the motion tracker and agree here
    np.testing.assert_allclose(pair_features(data, a, b, 10), features)


def _link_by_loop(labels, frames, reference, max_age, min_gap):
    """The linking rule, one track at a time with plain Python."""
    tracks = sorted({int(t) for t in labels if t >= 0},
                    key=lambda t: (frames[labels == t].min(), t))
    head, chain = {}, {}
    for t in tracks:
        refs = reference[(labels == t) & (reference >= 0)]
        values, counts = np.unique(refs, return_counts=True)
        ref = int(values[np.argmax(counts)]) if len(values) else -1
        start, end = frames[labels == t].min(), frames[labels == t].max()
        if ref >= 0 and ref in chain and chain[ref][1] + min_gap < start <= chain[ref][1] + max_age:
            head[t] = chain[ref][0]
            chain[ref] = (chain[ref][0], end)
        else:
            head[t] = t
            if ref >= 0:
                chain[ref] = (t, end)
    return np.array([head[int(t)] if t >= 0 else -1 for t in labels])


@pytest.mark.parametrize("seed", range(20))
def test_link_tracks_against_a_loop(seed):
    rng = np.random.default_rng(seed)
    frames = np.sort(rng.integers(0, 60, 80))
    labels = rng.integers(-1, 10, 80)
    reference = np.where(rng.random(80) < 0.8, labels // 3, rng.integers(-1, 4, 80))
    got = link_tracks(labels, frames, reference, max_age=12, min_gap=3)
    expected = _link_by_loop(labels, frames, reference, 12, 3)
    assert adjusted_rand_score(expected[labels >= 0], got[labels >= 0]) == 1.0
    assert np.array_equal(got < 0, labels < 0)


def test_linking_joins_only_what_the_problem_could_not():
    """Two pieces of one walker 6 frames apart are joined; 2 apart (within min_gap) or
    overlapping pieces, or 20 apart (over max_age), are not."""
    frames = np.array([0, 1, 2, 8, 9, 12, 13, 40, 41])
    pieces = np.array([0, 0, 0, 1, 1, 2, 2, 3, 3])
    reference = np.zeros(9, dtype=np.int64)
    linked = link_tracks(pieces, frames, reference, max_age=10, min_gap=3)
    assert linked[0] == linked[3] != linked[5] and linked[7] != linked[5]
    overlap = link_tracks(np.array([0, 0, 1, 1]), np.array([0, 5, 3, 9]), np.zeros(4, int), 10, 0)
    assert overlap[0] != overlap[2]


def test_neal_starts_from_the_warm_start():
    """One read of one sweep lands on the true tracks' energy when started there, and far
    above it from a random start."""
    from qvision import solve
    from qvision.problems.mot import FrameAssignmentMOT, synthetic_scenario
    from qvision.problems.mot.window_solve import window_slots

    scenario = synthetic_scenario(12, 4, sigma=0.2, max_gap=3, seed=2)
    p = scenario.problem
    warm = window_slots(scenario.objects, p.frame_of, p.num_tracks, 3)
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    started = FrameAssignmentMOT(p.counts, similarity, p.num_tracks, warm_start=warm)
    warm_energy = float(started.compile().objective(started.encode(warm))[0])
    params = dict(solver="neal", num_reads=1, num_sweeps=1, seed=0)
    hot = solve(p, **params)
    cold = solve(started, **params)
    assert cold.best is not None and cold.objective <= warm_energy + 1e-9
    assert hot.best is None or hot.objective > warm_energy + 1.0


def test_neal_starts_its_warm_share_of_reads_from_the_warm_start():
    """Of 20 one-sweep reads, the warm share stay at the start's energy (or below), bar a
    read or two, and the others, from random states, end above it."""
    from qvision import solve
    from qvision.problems.mot import FrameAssignmentMOT, synthetic_scenario
    from qvision.problems.mot.window_solve import window_slots

    scenario = synthetic_scenario(12, 4, sigma=0.2, max_gap=3, seed=2)
    p = scenario.problem
    warm = window_slots(scenario.objects, p.frame_of, p.num_tracks, 3)
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    started = FrameAssignmentMOT(p.counts, similarity, p.num_tracks, warm_start=warm)
    program = started.compile()
    warm_energy = float(program.objective(started.encode(warm))[0])
    for share, near in ((0.25, 5), (0.5, 10), (1.0, 20)):
        solution = solve(started, solver="neal", num_reads=20, num_sweeps=1, seed=0,
                         warm_share=share)
        objectives = program.objective(solution.result.samples)
        feasible = solution.result.feasible
        at_start = np.count_nonzero(feasible & (objectives <= warm_energy + 1e-9))
        # A cold sweep may still leave the start (a penalty row is cheap at the first
        # multipliers); a random start never reaches it in one sweep.
        assert near - 2 <= at_start <= near, (share, at_start)
    from qvision import ValidationError
    with pytest.raises(ValidationError, match="warm_share"):
        solve(started, solver="neal", warm_share=1.5)


@pytest.mark.parametrize("weight", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("timed", [False, True])
def test_blend_motion_against_a_loop(weight, timed):
    """Every pair's score moved towards +1 (one motion track), −1 (two tracks alive at one
    frame; without frames, any two) or 0 (tracks one after the other, a side untracked),
    written out pair by pair."""
    from qvision.problems.mot.motion import blend_motion
    rng = np.random.default_rng(3)
    labels = rng.integers(-1, 6, 40)
    frames = 1 + 5 * np.maximum(labels, 0) + rng.integers(0, 7, 40)  # neighbours overlap, others follow
    pairs = np.column_stack([rng.integers(0, 40, 300), rng.integers(0, 40, 300), rng.uniform(-1, 1, 300)])
    got = blend_motion(pairs, labels, weight, frames if timed else None)

    def span(track):
        return frames[labels == track].min(), frames[labels == track].max()

    for (i, j, s), (_, _, blended) in zip(pairs, got):
        a, b = labels[int(i)], labels[int(j)]
        if a < 0 or b < 0:
            m = 0.0
        elif a == b:
            m = 1.0
        else:
            (fa, la), (fb, lb) = span(a), span(b)
            m = -1.0 if not timed or (fa <= lb and fb <= la) else 0.0
        assert blended == pytest.approx((1 - weight) * s + weight * m, abs=1e-12)
    assert np.array_equal(got[:, :2], pairs[:, :2])
    if timed and weight:
        a, b = labels[pairs[:, 0].astype(int)], labels[pairs[:, 1].astype(int)]
        after = (a >= 0) & (b >= 0) & (np.abs(a - b) > 1)  # tracks one after the other
        assert after.any() and np.allclose(got[after, 2], (1 - weight) * pairs[after, 2])


def test_tracking_at_full_motion_weight_returns_the_motion_tracks():
    """With every pair scored +1 or −1 by the motion tracker, the windowed problem's
    optimum is the motion tracker's partition, here one that breaks person 0 at a 2-frame
    miss (max_age 1); the similarity alone (weight 0) bridges that gap within Δf_max."""
    from qvision.problems.mot import track_detections
    data = _walkers(seed=4, people=3, missed=(10, 12))
    off = dict(workers=0, progress=False, max_age=1, link=False, reconnect=False, hops=False,
               crossings=False, drop_duplicates=False, fill=False, smooth=0)
    motion = motion_tracker(data, max_age=1)
    assert len(np.unique(motion[data.ids == 0])) == 2
    full = track_detections(data, motion_weight=1.0, **off).labels
    assert adjusted_rand_score(motion, full) == 1.0
    alone = track_detections(data, motion_weight=0.0, **off).labels
    assert adjusted_rand_score(data.ids, alone) == 1.0


def test_missed_share_against_a_loop_over_tracks():
    """The miss rate the tracks see, track by track: frames of its span without a box over
    the span, weighted by its boxes, tracks under 5 boxes and untracked boxes left out."""
    from qvision.problems.mot.motion import missed_share
    rng = np.random.default_rng(3)
    labels = rng.integers(-1, 12, 400)
    frames = rng.permutation(np.arange(400)) // 2  # two boxes a frame, any track
    rates, weights = [], []
    for t in range(12):
        f = np.unique(frames[labels == t])  # a track's boxes, frame by frame
        n = int((labels == t).sum())
        if n >= 5:
            span = f.max() - f.min() + 1
            rates.append((span - n) / span)
            weights.append(n)
    assert missed_share(labels, frames) == pytest.approx(np.dot(rates, weights) / np.sum(weights), abs=1e-12)
    assert missed_share(np.full(5, -1), np.arange(5)) == 0.0
    assert missed_share(np.zeros(4, dtype=int), np.arange(4)) == 0.0  # no track of 5 boxes


def test_default_motion_weight_follows_the_miss_rate():
    """By default the motion tracker's weight is 0 on detections that miss nobody and the
    automatic weight where 40 % of the boxes are missed (``None`` or ``"auto"``); an
    explicit weight is kept, and a weight out of [0, 1] or a word other than auto is one
    ParameterError."""
    from qvision.errors import ParameterError
    from qvision.problems.mot import track_detections
    from qvision.problems.mot.config import AUTO_MOTION_MISSED, AUTO_MOTION_WEIGHT
    from qvision.problems.mot.motion import missed_share
    off = dict(workers=0, progress=False)
    clean = _walkers(seed=5, people=3, frames=60, missed=(0, 0))
    assert missed_share(motion_tracker(clean), clean.frames) == 0.0
    assert track_detections(clean, **off).motion_weight == 0.0
    rng = np.random.default_rng(2)
    sparse = clean.subset(rng.random(len(clean)) >= 0.4)
    share = missed_share(motion_tracker(sparse), sparse.frames)
    assert share > AUTO_MOTION_MISSED
    got = track_detections(sparse, **off)
    assert got.motion_weight == AUTO_MOTION_WEIGHT
    assert track_detections(sparse, motion_weight="auto", **off).motion_weight == AUTO_MOTION_WEIGHT
    explicit = track_detections(sparse, motion_weight=0.0, **off)
    assert explicit.motion_weight == 0.0
    assert track_detections(sparse, motion_weight=0.5, **off).motion_weight == 0.5
    for bad in (-0.1, 1.5, "auto-ish", float("nan")):
        with pytest.raises(ParameterError, match="motion_weight"):
            track_detections(sparse, motion_weight=bad, **off)


def test_match_margins_against_a_loop():
    """Each box's margin, box by box: its match's IoU over the best other track on it, the
    best other box on its track and the threshold (over 1 − threshold); a new box's
    threshold over its best IoU (over the threshold); and the
    tracker's labels are the same with and without margins."""
    from qvision.boxes import _match_margins, min_cost_assignment, track_boxes
    rng = np.random.default_rng(8)
    for _ in range(30):
        iou = rng.uniform(0, 1, (rng.integers(1, 5), rng.integers(1, 5))) ** 2
        tracks, dets = min_cost_assignment(-iou)
        good = iou[tracks, dets] >= 0.3
        got = _match_margins(iou, tracks[good], dets[good], 0.3)
        for d in range(iou.shape[1]):
            if d in dets[good]:
                t = tracks[good][list(dets[good]).index(d)]
                rivals = [iou[u, d] for u in range(iou.shape[0]) if u != t]
                rivals += [iou[t, e] for e in range(iou.shape[1]) if e != d]
                want = (iou[t, d] - max(rivals + [0.3])) / 0.7
            else:
                want = (0.3 - iou[:, d].max()) / 0.3
            assert got[d] == pytest.approx(min(max(want, 0.0), 1.0))
    data = _walkers(seed=5, people=4)
    labels, margins = track_boxes(data.frames, data.boxes, margins=True)
    assert np.array_equal(labels, track_boxes(data.frames, data.boxes))
    assert margins.shape == labels.shape and margins.min() >= 0 and margins.max() <= 1
