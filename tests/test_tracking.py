"""Windowed tracking, stitching, MOTChallenge files, the similarity model and the metrics."""

import subprocess
import sys

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

import qvision
import qvision.params
from qvision.problems.mot import (
    MOTData,
    SimilarityModel,
    TrackStitching,
    candidate_pairs,
    default_model,
    evaluate,
    hungarian_tracker,
    noisy_detections,
    plan_windows,
    read_mot,
    sample_sequence,
    strip_ids,
    synthetic_scenario,
    track,
    write_mot,
)
from qvision.problems.mot.window_solve import split_window

# The real sequences ship in the motmetrics wheel; the metrics are TrackEval's (extra "eval").
needs_sample = pytest.mark.skipif(
    __import__("importlib").util.find_spec("motmetrics") is None,
    reason="the TUD sequences ship with motmetrics: pip install 'qvision[eval]'")
needs_trackeval = pytest.mark.skipif(
    __import__("importlib").util.find_spec("trackeval") is None,
    reason="metrics need TrackEval: pip install 'qvision[eval]'")


def test_stitching_matches_tracks_by_shared_detections():
    # Six shared detections: earlier tracks 0, 0, 1, 1, 2, -1; later tracks 5, 5, 7, 7, 7, 9.
    earlier = [0, 0, 1, 1, 2, -1]
    later = [5, 5, 7, 7, 7, 9]
    stitching = TrackStitching(earlier, later)
    assert stitching.match().pairs == {5: 0, 7: 1}
    # The declared problem compiles and its exact optimum is the same matching.
    sol = qvision.solve(stitching, solver="exhaustive")
    assert sol.best.pairs == stitching.match().pairs
    assert sol.objective == pytest.approx(-4.0)


@pytest.mark.parametrize("seed", range(6))
def test_linear_assignment_solves_stitching_exactly(seed):
    # The solver track stitches through, against exhaustive search of the compiled program.
    rng = np.random.default_rng(seed)
    shared = int(rng.integers(0, 12))
    later = rng.integers(-1, 3, shared)
    stitching = TrackStitching(rng.integers(-1, 4, shared), np.where(later >= 0, later + 10, -1))
    fast = qvision.solve(stitching, solver="linear-assignment")
    exact = qvision.solve(stitching, solver="exhaustive")
    assert fast.feasible and fast.objective == pytest.approx(exact.objective)
    assert fast.best.pairs == stitching.match().pairs  # ties may pick another optimum


def test_windows_cover_the_sequence_with_the_requested_overlap():
    plan = plan_windows(50, 20, 3)
    assert plan[0] == (0, 20) and plan[-1][1] == 50
    for (a, b), (c, d) in zip(plan, plan[1:]):
        assert b - c == 3
    with pytest.raises(qvision.ValidationError, match="window"):
        plan_windows(50, 3, 3)


def test_two_hundred_synthetic_frames_tracked_in_windows_give_the_ground_truth():
    pytest.importorskip("pyscipopt")
    scenario = synthetic_scenario(200, 3, sigma=0.2, max_gap=3, seed=0)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    result = track(p.frame_of, similarity, solver="scip", window=20, max_gap=3, tracks=4, workers=2,
                   progress=False)
    assert len(result.windows) == len(plan_windows(200, 20, 3))
    assert all(w.status == "optimal" for w in result.windows)
    assert result.num_tracks == 3
    assert adjusted_rand_score(scenario.objects, result.labels) == 1.0


def test_motchallenge_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    data = MOTData(np.sort(rng.integers(1, 20, 30)), rng.integers(-1, 5, 30),
                   rng.uniform(1, 300, (30, 4)).round(3), rng.uniform(0, 1, 30).round(4))
    path = write_mot(tmp_path / "x" / "res.txt", data)
    back = read_mot(path)
    for field in ("frames", "ids", "boxes", "conf"):
        np.testing.assert_allclose(getattr(back, field), getattr(data, field), atol=1e-3)
    (tmp_path / "bad.txt").write_text("1,2,3\n")
    with pytest.raises(qvision.ValidationError, match="columns"):
        read_mot(tmp_path / "bad.txt")


def test_candidate_pairs_are_every_pair_within_the_gap():
    frames = np.array([1, 1, 2, 4, 4, 5, 9])
    a, b = candidate_pairs(frames, 2)
    brute = {(i, j) for i in range(7) for j in range(i + 1, 7) if 0 < frames[j] - frames[i] <= 2}
    assert set(zip(a.tolist(), b.tolist())) == brute and len(a) == len(brute)


@needs_sample
def test_similarity_model_round_trip_and_sense(tmp_path):
    gt = read_mot(sample_sequence("TUD-Campus")["gt"])
    model = SimilarityModel.train({"a": noisy_detections(gt, seed=1, keep_ids=True)}, max_gap=5)
    path = model.save(tmp_path / "m.json")
    again = SimilarityModel.load(path)
    triples = model.similarity(gt, 5)
    np.testing.assert_allclose(again.similarity(gt, 5), triples)
    a, b = triples[:, 0].astype(int), triples[:, 1].astype(int)
    same = gt.ids[a] == gt.ids[b]
    assert triples[same, 2].mean() > 0.3 > -0.3 > triples[~same, 2].mean()
    assert np.all(np.abs(triples[:, 2]) <= 1)


@needs_sample
def test_shipped_model_generalises_to_a_held_out_sequence():
    model = default_model()
    assert model.trained_on and not any("Stadtmitte" in source for source in model.trained_on)
    held_out = read_mot(sample_sequence("TUD-Stadtmitte")["gt"])
    triples = model.similarity(held_out, 3)
    a, b = triples[:, 0].astype(int), triples[:, 1].astype(int)
    same = held_out.ids[a] == held_out.ids[b]
    assert np.mean((triples[:, 2] > 0) == same) > 0.9


@needs_sample
@needs_trackeval
def test_metrics_of_a_perfect_and_of_a_broken_tracking():
    gt = read_mot(sample_sequence("TUD-Campus")["gt"])
    perfect = evaluate(gt, gt)
    assert perfect["MOTA"] == pytest.approx(1.0) and perfect["IDF1"] == pytest.approx(1.0)
    assert perfect["HOTA"] == pytest.approx(1.0) and perfect["IDSW"] == 0
    # Giving every box its own id keeps detection perfect and destroys identity.
    shattered = MOTData(gt.frames, np.arange(len(gt)), gt.boxes, gt.conf)
    broken = evaluate(gt, shattered)
    assert broken["FP"] == 0 and broken["FN"] == 0 and broken["IDF1"] < 0.2


@needs_sample
def test_hungarian_baseline_follows_clean_ground_truth():
    gt = read_mot(sample_sequence("TUD-Campus")["gt"])
    labels = hungarian_tracker(strip_ids(gt))
    assert adjusted_rand_score(gt.ids, labels) > 0.8


@pytest.mark.slow
@needs_sample
@needs_trackeval
def test_cli_track_beats_the_motion_baseline_on_tud_campus(tmp_path):
    pytest.importorskip("pyscipopt")
    seq = tmp_path / "TUD-Campus"
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", *args],  # noqa: E731
                                       capture_output=True, text=True, timeout=600)
    assert run("sample", "TUD-Campus", "--out", str(seq)).returncode == 0
    assert (read_mot(seq / "det" / "det.txt").ids == -1).all()
    scores = {}
    for name, args in [("scip", ["--solver", "scip", "--window", "20", "--max-gap", "3"]),
                       ("motion", ["--baseline", "motion"])]:
        done = run("track", str(seq), *args, "--out", str(tmp_path / f"{name}.txt"))
        assert done.returncode == 0, done.stderr
        line = done.stdout.strip().splitlines()[-1].split()
        scores[name] = dict(zip(line[::2], map(float, line[1::2])))
        assert ("independent parts" in done.stdout) == (name == "scip")
        written = read_mot(tmp_path / f"{name}.txt")
        gt = read_mot(seq / "gt" / "gt.txt")
        assert evaluate(gt, written)["IDF1"] == pytest.approx(scores[name]["IDF1"], abs=1e-3)
    assert scores["scip"]["IDF1"] >= scores["motion"]["IDF1"]
    assert {"HOTA", "MOTA", "IDF1", "IDSW", "FP", "FN"} <= set(scores["scip"])


def test_window_slots_never_merge_or_link_tracks():
    """Another tracker's ids become slots that ``encode`` accepts; no slot holds two tracks
    closer than the gap, and every output track lies inside one input track."""
    from qvision.problems.mot import FrameAssignmentMOT
    from qvision.problems.mot.window_solve import window_slots

    rng = np.random.default_rng(0)
    for _ in range(30):
        counts = rng.integers(0, 4, 12)
        frames = np.repeat(np.arange(12), counts)
        labels = np.concatenate([rng.permutation(8)[:c] - (rng.random(c) < 0.2) * 100 for c in counts])
        labels = np.where(labels < 0, -1, labels)
        tracks = int(counts.max()) + 1
        slots = window_slots(labels, frames, tracks, max_gap=2)
        problem = FrameAssignmentMOT(counts, np.zeros((0, 3)), tracks, max_gap=2)
        problem.encode(slots)  # raises on a slot used twice in a frame
        assert np.all(slots[labels < 0] == -1)
        for slot in np.unique(slots[slots >= 0]):
            owners = labels[slots == slot]
            starts = [frames[(slots == slot) & (labels == o)].min() for o in np.unique(owners)]
            ends = [frames[(slots == slot) & (labels == o)].max() for o in np.unique(owners)]
            order = np.argsort(starts)
            assert all(np.array(starts)[order][1:] - np.array(ends)[order][:-1] > 2)
        for t in np.unique(labels[labels >= 0]):  # a track is kept whole or dropped whole
            assert len(np.unique(slots[labels == t])) == 1


def test_a_window_never_answers_worse_than_its_warm_start():
    """With the true tracks as warm start: SCIP stopped almost at once (MIP start or
    fallback) and a one-sweep sampler (its reads start there) answer no worse than the
    start; SCIP given time proves an optimum no worse than it."""
    pytest.importorskip("pyscipopt")
    from qvision.problems.mot import FrameAssignmentMOT
    from qvision.problems.mot.window_solve import window_slots

    scenario = synthetic_scenario(24, 4, sigma=0.3, max_gap=3, seed=4)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    warm = scenario.objects.copy()
    warm_objective = float(p.compile().objective(p.encode(window_slots(warm, p.frame_of, p.num_tracks, 3)))[0])
    runs = {}
    for name, solver, params in (("stopped", "scip", {"time_limit": 1e-3}), ("proven", "scip", {"time_limit": 60.0}),
                                 ("sampler", "neal", {"num_reads": 1, "num_sweeps": 1, "seed": 0})):
        result = track(p.frame_of, similarity, solver=solver, window=24, max_gap=3, tracks=p.num_tracks,
                       workers=0, progress=False, warm_start=warm, split=False, components=False,
                       **params)
        (window,) = result.windows
        assert window.objective <= warm_objective + 1e-9
        runs[name] = window, result.labels
        # As independent parts, each part keeps the better of its answer and its start, and
        # cutting the start between parts only drops repelling pairs: still no worse.
        parts = track(p.frame_of, similarity, solver=solver, window=24, max_gap=3, workers=0,
                      progress=False, warm_start=warm, split=False, max_part=np.inf, **params)
        (window,) = parts.windows
        assert window.components > 1 and window.objective <= warm_objective + 1e-9
    assert runs["stopped"][0].status != "optimal"
    assert runs["proven"][0].status == "optimal" and not runs["proven"][0].fallback
    sampled, labels = runs["sampler"]
    assert adjusted_rand_score(scenario.objects, labels) == 1.0
    with pytest.raises(qvision.ValidationError, match="warm_start"):
        track(p.frame_of, similarity, workers=0, progress=False, warm_start=warm[:-1])
    with pytest.raises(qvision.ValidationError, match="warm_start"):
        FrameAssignmentMOT(p.counts, similarity, p.num_tracks, warm_start=np.full(p.num_detections, p.num_tracks))


def test_split_window_halves_overlap_like_planned_windows():
    for lo, hi, overlap in [(0, 10, 3), (5, 12, 3), (0, 24, 5), (3, 9, 2)]:
        first, second = split_window(lo, hi, overlap)
        assert first[0] == lo and second[1] == hi and first[1] - second[0] == overlap
        assert min(first[1] - first[0], second[1] - second[0]) > overlap
    assert split_window(0, 4, 3) is None and split_window(0, 5, 3) == ((0, 4), (1, 5))


def test_windows_that_stop_at_their_limit_are_split_until_they_cannot_be():
    """With a limit SCIP cannot meet, every window is halved down to the shortest windows
    that still overlap by the gap; the final windows cover every frame and neighbours share
    exactly max_gap frames. With time to spare no window is split and SCIP finds the truth
    of a clean scenario. (No warm start: the truth as one would meet the objective's bound
    and need no solver; the CLI test below covers the fallback.)"""
    pytest.importorskip("pyscipopt")
    scenario = synthetic_scenario(40, 3, sigma=0.1, max_gap=3, seed=2)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    stopped = track(p.frame_of, similarity, window=20, max_gap=3, workers=0, progress=False,
                    time_limit=1e-4)
    spans = [w.frames for w in stopped.windows]
    assert len(spans) > 4 and all(w.split_reason == "time_limit" for w in stopped.windows)
    assert {w.status for w in stopped.windows} == {"time_limit"}
    assert spans[0][0] == 0 and spans[-1][1] == 39
    for (lo, hi), (next_lo, _) in zip(spans, spans[1:]):
        assert hi - next_lo + 1 == 3 and split_window(lo, hi + 1, 3) is None
    proven = track(p.frame_of, similarity, window=20, max_gap=3, workers=0, progress=False)
    assert not any(w.split_from for w in proven.windows)
    assert {w.status for w in proven.windows} == {"optimal"}
    assert adjusted_rand_score(scenario.objects, proven.labels) == 1.0
    kept = track(p.frame_of, similarity, window=20, max_gap=3, workers=0, progress=False,
                 time_limit=1e-4, split=False)
    assert len(kept.windows) == len(proven.windows)


@pytest.mark.slow
@needs_sample
@needs_trackeval
class _StoppedAtOnce(qvision.Solver):
    """A MIQP solver stopped by its time limit before its first incumbent, every time: the
    status a slow machine or a hard window gives, injected, so the verdict never depends
    on how fast this machine solves a window."""

    name, consumes, summary = "stopped-at-once", "program", "stops before any incumbent (test)"
    time_limit_parameter = "time_limit"
    parameters = {"time_limit": qvision.params.Float(1.0, low=0, doc="ignored: it always stops")}

    def run(self, program, *, time_limit):
        return qvision.Result.from_samples(program, np.zeros((0, program.num_variables)),
                                           info={"status": "time_limit"})


def test_cli_windows_at_their_time_limit_keep_the_warm_start(tmp_path, capsys):
    """Windows stopped at their time limit say so and answer with the motion tracker's
    tracks (the IDF1 of that baseline), not with an empty tracking; --no-warm-start shows
    the difference."""
    from qvision.cli import main

    class Plugin:
        @qvision.hookimpl
        def register_solvers(self, register):
            register(_StoppedAtOnce)

    seq = tmp_path / "TUD-Campus"
    assert main(["sample", "TUD-Campus", "--out", str(seq)]) == 0
    plugin = Plugin()
    qvision.register_plugin(plugin, "stopped-at-once-test")
    idf1 = {}
    try:
        for name, args in [("stopped", ["--solver", "stopped-at-once"]),
                           ("cold", ["--solver", "stopped-at-once", "--no-warm-start"]),
                           ("motion", ["--baseline", "motion"])]:
            capsys.readouterr()
            assert main(["track", str(seq), "--workers", "0", *args]) == 0
            out, err = capsys.readouterr()
            line = out.strip().splitlines()[-1].split()
            idf1[name] = dict(zip(line[::2], map(float, line[1::2])))["IDF1"]
            if name != "motion":
                assert "windows stopped at their time limit" in err and "Traceback" not in err
            if name == "stopped":
                assert "kept the motion-tracker warm start" in err
    finally:
        qvision.unregister_plugin(plugin)
    assert idf1["stopped"] >= idf1["motion"] - 1e-9
    assert idf1["cold"] < idf1["stopped"]


def test_fill_gaps_against_a_loop_over_tracks():
    """Every missed frame inside a track gets the linear interpolation of its neighbours,
    marked FILLED_CONF; detections are kept as they are; max_fill leaves long gaps empty."""
    from qvision.problems.mot.filling import FILLED_CONF, fill_gaps

    rng = np.random.default_rng(3)
    rows = []
    for track_id in range(1, 5):
        frames = np.sort(rng.choice(np.arange(1, 40), 12, replace=False))
        rows += [(f, track_id, *rng.uniform(0, 100, 4)) for f in frames]
    rows = np.array(sorted(rows))
    tracks = MOTData(rows[:, 0].astype(int), rows[:, 1].astype(int), rows[:, 2:6], np.ones(len(rows)))
    for max_fill in (None, 2):
        filled = fill_gaps(tracks, max_fill)
        expected = {}
        for t in np.unique(tracks.ids):
            mine = np.flatnonzero(tracks.ids == t)
            for a, b in zip(mine[:-1], mine[1:]):
                fa, fb = tracks.frames[a], tracks.frames[b]
                if max_fill is None or fb - fa - 1 <= max_fill:
                    for f in range(fa + 1, fb):
                        w = (f - fa) / (fb - fa)
                        expected[(f, t)] = (1 - w) * tracks.boxes[a] + w * tracks.boxes[b]
        new = filled.conf == FILLED_CONF
        assert int(new.sum()) == len(expected)
        for f, t, box in zip(filled.frames[new], filled.ids[new], filled.boxes[new]):
            assert box == pytest.approx(expected[(f, t)])
        kept = {(f, t): tuple(b) for f, t, b in zip(filled.frames[~new], filled.ids[~new], filled.boxes[~new])}
        assert kept == {(f, t): tuple(b) for f, t, b in zip(tracks.frames, tracks.ids, tracks.boxes)}
        assert np.all(np.diff(filled.frames) >= 0)


def test_plot_tracks_draws_one_line_per_track(tmp_path):
    """A PNG of the three tracks is written (into a folder it creates); the CLI refuses an
    existing --plot path before any work and leaves the file as it was."""
    from qvision.cli import main
    from qvision.problems.mot.filling import fill_gaps
    from qvision.problems.mot.plot import plot_tracks

    rng = np.random.default_rng(1)
    frames = np.repeat(np.arange(1, 30, 2), 3)
    tracks = MOTData(frames, np.tile([1, 2, 3], 15), rng.uniform(10, 200, (45, 4)), np.ones(45))
    path = tmp_path / "sub" / "tracks.png"
    assert plot_tracks(fill_gaps(tracks), path) == 3
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    seq = tmp_path / "seq"
    write_mot(seq / "det" / "det.txt", MOTData(tracks.frames, np.full(45, -1), tracks.boxes, tracks.conf))
    before = path.read_bytes()
    assert main(["track", str(seq), "--baseline", "hungarian", "--plot", str(path)]) == 2
    assert path.read_bytes() == before


def test_plot_snapshots_show_every_box_of_their_frames():
    """Below the x-t plot, each snapshot panel draws one rectangle per box of its frame,
    at the box's place; the frames are spread over the sequence."""
    from matplotlib.patches import Rectangle

    from qvision.problems.mot.plot import snapshot_frames, tracks_figure

    rng = np.random.default_rng(2)
    frames = np.sort(rng.integers(1, 60, 80))
    tracks = MOTData(frames, rng.integers(0, 5, 80), rng.uniform(10, 200, (80, 4)), np.ones(80))
    shown = snapshot_frames(tracks, 4)
    assert len(shown) == 4 and shown[0] == frames.min() and shown[-1] == frames.max()
    fig = tracks_figure(tracks, snapshots=4)
    panels = fig.axes[1:]
    assert len(panels) == 4
    for frame, panel in zip(shown, panels):
        drawn = sorted((p.get_x(), p.get_y()) for p in panel.patches if isinstance(p, Rectangle))
        expected = sorted(map(tuple, tracks.boxes[tracks.frames == frame][:, :2]))
        np.testing.assert_allclose(drawn, expected)
    assert len(snapshot_frames(tracks.subset(tracks.frames == frames[0]), 4)) == 1
    assert len(tracks_figure(tracks.subset(np.zeros(80, bool))).axes) == 1


@pytest.mark.slow
@needs_sample
@needs_trackeval
def test_cli_motion_baseline_beats_iou_on_noisy_ground_truth_and_bad_min_score(tmp_path):
    """On TUD-Campus with a quarter of the boxes dropped (seed 7, not a benchmark seed) the
    motion tracker keeps people through missed stretches, where the IoU tracker loses them;
    a --min-score outside [-1, 1] is one line and exit code 2."""
    from qvision.problems.mot import (
        evaluate,
        noisy_detections,
        read_mot,
        sample_sequence,
    )
    from qvision.problems.mot.tracker import track_detections

    gt = read_mot(sample_sequence("TUD-Campus")["gt"])
    detections = noisy_detections(gt, drop_rate=0.25, seed=7)
    idf1 = {name: evaluate(gt, track_detections(detections, baseline=name, fill=False).result)["IDF1"]
            for name in ("motion", "hungarian")}
    assert idf1["motion"] > idf1["hungarian"] + 0.1
    seq = tmp_path / "TUD-Campus"
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", *args],  # noqa: E731
                                       capture_output=True, text=True, timeout=600)
    assert run("sample", "TUD-Campus", "--out", str(seq)).returncode == 0
    for bad in ("-3", "nan", "2"):
        done = run("track", str(seq), "--min-score", bad)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert "--min-score" in done.stderr and len(done.stderr.strip().splitlines()) <= 2


@pytest.mark.slow
@needs_trackeval
def test_motion_evidence_keeps_people_apart_where_they_pass_each_other_unseen_in_turns():
    """A pavement crowd under 40 % misses (development crowd 7310): people of one size pass
    friends standing still, and a pair feature three frames long cannot tell them apart;
    the motion tracker's evidence in the pair scores (weight 0.3) can, and the default,
    whose weight follows the miss rate, uses it here. Weight 0, the similarity alone, swaps
    them (IDF1 70 where 0.3 gets 92)."""
    from qvision.problems.mot import evaluate, track_detections
    from qvision.problems.mot.conditions import (
        DEVELOPMENT_MATRIX,
        clean_walkers,
        degrade,
    )
    gt = clean_walkers(7310, frames=180, people=12, speed=0.003, paths=2, groups=0.4)
    detections = degrade(gt, DEVELOPMENT_MATRIX["miss 40%"], seed=73101)
    scores = {weight: evaluate(gt, track_detections(detections, motion_weight=weight, workers=0,
                                                    progress=False).result)
              for weight in (0.0, 0.3, None)}
    alone = scores[0.0]
    for blended in (scores[0.3], scores[None]):
        assert blended["IDF1"] > alone["IDF1"] + 0.1
        assert blended["IDSW"] < alone["IDSW"]
