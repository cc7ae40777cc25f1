"""Windows solved as their independent parts: the parts, the optimum they give, the halving."""

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp
from sklearn.metrics import adjusted_rand_score

import qvision
from qvision.problems.mot import FrameAssignmentMOT, synthetic_scenario, track
from qvision.problems.mot.components import attraction_components
from qvision.problems.mot.window_solve import split_window


def random_pairs(rng, frame_of, density=0.5):
    """Scored pairs of detections in different frames: some attracting, some repelling."""
    a, b = np.triu_indices(len(frame_of), 1)
    keep = (frame_of[a] != frame_of[b]) & (rng.random(len(a)) < density)
    return np.column_stack([a[keep], b[keep], rng.uniform(-1, 1, keep.sum())])


def attraction_graph(frame_of, pairs, max_gap):
    """The attracting pairs within the gap as a networkx graph over every detection."""
    graph = nx.Graph()
    graph.add_nodes_from(range(len(frame_of)))
    graph.add_edges_from((int(a), int(b)) for a, b, s in pairs
                         if s > 0 and abs(frame_of[int(a)] - frame_of[int(b)]) <= max_gap)
    return graph


@pytest.mark.parametrize("seed", range(5))
def test_parts_are_the_connected_components_of_the_attracting_pairs(seed):
    rng = np.random.default_rng(seed)
    frame_of = np.sort(rng.integers(0, 12, 40))
    pairs = random_pairs(rng, frame_of, density=0.08)
    graph = attraction_graph(frame_of, pairs, 3)
    expected = sorted(sorted(c) for c in nx.connected_components(graph))
    parts = attraction_components(frame_of, pairs, 3)
    assert [part.tolist() for part in parts] == expected
    assert np.array_equal(np.sort(np.concatenate(parts)), np.arange(len(frame_of)))
    assert attraction_components(np.zeros(0, dtype=int), np.zeros((0, 3)), 3) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_the_parts_optima_add_up_to_the_whole_problems_optimum(seed):
    """The claim of :mod:`components`, by brute force: with a track for every detection, the
    exhaustive optimum of the whole problem equals the sum of its parts' optima."""
    rng = np.random.default_rng(seed)
    counts = np.array([2, 2, 1, 2])
    frame_of = np.repeat(np.arange(len(counts)), counts)
    pairs = random_pairs(rng, frame_of, density=0.8)
    # Two planted groups: pairs across them only repel (dropped between parts), pairs
    # within them attract or repel.
    group = np.arange(len(frame_of)) % 2
    across = group[pairs[:, 0].astype(int)] != group[pairs[:, 1].astype(int)]
    pairs[across, 2] = -np.abs(pairs[across, 2])
    n = len(frame_of)
    whole = qvision.solve(FrameAssignmentMOT(counts, pairs, n, max_gap=2), solver="exhaustive")
    total = 0.0
    for part in attraction_components(frame_of, pairs, 2):
        position = np.full(n, -1)
        position[part] = np.arange(len(part))
        inside = (position[pairs[:, 0].astype(int)] >= 0) & (position[pairs[:, 1].astype(int)] >= 0)
        # A sparse matrix: three pairs of three detections as rows would read as a matrix.
        local = sp.coo_matrix((pairs[inside, 2], (position[pairs[inside, 0].astype(int)],
                                                  position[pairs[inside, 1].astype(int)])),
                              shape=(len(part), len(part)))
        frames = frame_of[part] - frame_of[part[0]]
        problem = FrameAssignmentMOT(np.bincount(frames), local, len(part), max_gap=2)
        total += qvision.solve(problem, solver="exhaustive").objective
    assert len(attraction_components(frame_of, pairs, 2)) > 1  # the claim is not vacuous
    assert total == pytest.approx(whole.objective)


@pytest.mark.parametrize("seed", [0, 3])
def test_windows_as_parts_track_like_whole_windows(seed):
    """SCIP on every window whole and on its parts: the same tracks and, window by window,
    the same proven objective (the parts' track counts do not bind here)."""
    pytest.importorskip("pyscipopt")
    scenario = synthetic_scenario(30, 4, sigma=0.3, max_gap=3, seed=seed)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    runs = [track(p.frame_of, similarity, window=12, max_gap=3, workers=0, progress=False,
                  components=components, max_part=np.inf) for components in (True, False)]
    parts, whole = runs
    assert adjusted_rand_score(whole.labels, parts.labels) == 1.0
    for a, b in zip(parts.windows, whole.windows):
        assert a.status == b.status == "optimal"
        assert a.objective == pytest.approx(b.objective)
        assert a.components >= 1 and b.components == 1
    assert sum(w.variables for w in parts.windows) < sum(w.variables for w in whole.windows)


def test_windows_with_a_part_over_max_part_are_halved():
    """A part over ``max_part`` detections halves its window, recursively, until the parts
    fit or the window cannot be split; the halves still cover the sequence with overlaps of
    the gap, and every detection is labelled as without halving on a clean scenario."""
    pytest.importorskip("pyscipopt")
    scenario = synthetic_scenario(40, 3, sigma=0.1, max_gap=3, seed=2)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    halved = track(p.frame_of, similarity, window=30, max_gap=3, workers=0, progress=False,
                   max_part=8)
    spans = [w.frames for w in halved.windows]
    assert all(w.split_reason == "part_size" for w in halved.windows)
    assert spans[0][0] == 0 and spans[-1][1] == 39
    for (lo, hi), (next_lo, _) in zip(spans, spans[1:]):
        assert hi - next_lo + 1 == 3
    for w, (lo, hi) in zip(halved.windows, spans):
        assert w.largest <= 8 or split_window(lo, hi + 1, 3) is None
    plain = track(p.frame_of, similarity, window=30, max_gap=3, workers=0, progress=False,
                  max_part=float("inf"))
    assert not any(w.split_from for w in plain.windows)
    assert adjusted_rand_score(scenario.objects, halved.labels) == 1.0
    assert adjusted_rand_score(scenario.objects, plain.labels) == 1.0


@pytest.mark.parametrize("seed", range(4))
def test_the_bound_holds_and_the_direct_objective_is_the_programs(seed):
    """The lower bound never exceeds the exhaustive optimum (and meets it where attracting
    pairs never conflict); the direct objective of slot labels equals the compiled
    program's objective of the encoded sample, labelling by labelling."""
    from qvision.problems.mot.components import (
        labelling_objective,
        objective_lower_bound,
    )
    from qvision.problems.mot.window_solve import window_slots

    rng = np.random.default_rng(seed)
    counts = np.array([2, 1, 2, 2, 1])
    frame_of = np.repeat(np.arange(len(counts)), counts)
    pairs = random_pairs(rng, frame_of, density=0.6)
    problem = FrameAssignmentMOT(counts, pairs, 3, max_gap=2)
    best = qvision.solve(problem, solver="exhaustive")
    assert objective_lower_bound(frame_of, pairs, -0.1, 2) <= best.objective + 1e-9
    program = problem.compile()
    for _ in range(20):
        # Per frame, distinct tracks among 0..3 (3: a false positive), as a tracker gives.
        raw = np.concatenate([rng.permutation(4)[:c] for c in counts])
        labels = window_slots(np.where(raw == 3, -1, raw), frame_of, 3, 2)
        direct = labelling_objective(labels, frame_of, pairs, -0.1, 2)
        assert direct == pytest.approx(float(program.objective(problem.encode(labels))[0]))
    # One person per part, all pairs attracting: the bound is the optimum itself.
    chain = np.array([[0, 2, 0.7], [2, 4, 0.4], [0, 4, 0.2], [1, 3, 0.9]])
    two = FrameAssignmentMOT([2, 2, 1], chain, 3, max_gap=2)
    assert objective_lower_bound(two.frame_of, chain, -0.1, 2) == pytest.approx(
        qvision.solve(two, solver="exhaustive").objective)


def test_a_start_that_meets_the_bound_is_taken_without_a_solver():
    """Clean tracks as the warm start meet the bound: every part is certified (no solver
    variables) and the tracks are SCIP's proven ones; a wrong start is not certified."""
    pytest.importorskip("pyscipopt")
    scenario = synthetic_scenario(20, 3, sigma=0.0, max_gap=3, seed=1)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    run = lambda warm: track(p.frame_of, similarity, window=20, max_gap=3, workers=0,  # noqa: E731
                             progress=False, warm_start=warm)
    certified, solved = run(scenario.objects), run(None)
    (window,) = certified.windows
    assert window.certified == window.components and window.variables == 0
    assert window.objective == pytest.approx(solved.windows[0].objective)
    assert adjusted_rand_score(solved.labels, certified.labels) == 1.0
    wrong = scenario.objects.copy()
    wrong[:6] = wrong[:6][::-1]
    (window,) = run(wrong).windows
    assert window.certified < window.components and window.variables > 0


def test_max_part_below_one_is_refused():
    scenario = synthetic_scenario(6, 2, sigma=0.1, max_gap=3, seed=0)
    p = scenario.problem
    similarity = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    for bad in (0, -3, float("nan")):
        with pytest.raises(qvision.ValidationError, match="max_part"):
            track(p.frame_of, similarity, workers=0, progress=False, max_part=bad)


def random_labelling(rng, frame_of, tracks):
    """Per frame, distinct tracks (or -1) for its detections."""
    labels = np.full(len(frame_of), -1)
    for f in np.unique(frame_of):
        dets = np.flatnonzero(frame_of == f)
        options = rng.permutation(np.r_[np.arange(tracks), np.full(len(dets), -1)])
        labels[dets] = options[:len(dets)]
    return labels


@pytest.mark.parametrize("seed", range(6))
def test_cutting_tracks_into_attracted_pieces_never_raises_the_objective(seed):
    from qvision.problems.mot.components import cut_unattracted, labelling_objective

    rng = np.random.default_rng(seed)
    frame_of = np.sort(rng.integers(0, 10, 30))
    pairs = random_pairs(rng, frame_of, density=0.3)
    graph = attraction_graph(frame_of, pairs, 2)
    for _ in range(20):
        labels = random_labelling(rng, frame_of, 4)
        cut = cut_unattracted(labels, frame_of, pairs, 2)
        assert (labelling_objective(cut, frame_of, pairs, -0.1, 2)
                <= labelling_objective(labels, frame_of, pairs, -0.1, 2) + 1e-12)
        assert np.array_equal(cut < 0, labels < 0)
        assert np.array_equal(cut_unattracted(cut, frame_of, pairs, 2), cut)  # canonical
        for piece in np.unique(cut[cut >= 0]):
            members = np.flatnonzero(cut == piece)
            assert len(np.unique(labels[members])) == 1  # pieces of one track only
            assert len(np.unique(frame_of[members])) == len(members)
            # joined by attracting pairs on the original track (networkx, independently)
            assert len(members) == 1 or nx.is_connected(graph.subgraph(members.tolist()))
        assert [np.flatnonzero(cut == k)[0] for k in range(cut.max() + 1)] == sorted(
            np.flatnonzero(cut == k)[0] for k in range(cut.max() + 1))


def test_a_tie_between_one_track_and_two_is_settled_as_two():
    from qvision.problems.mot.components import cut_unattracted, labelling_objective

    # Detections 0 and 1 have no scored pair (pruned): together or apart they score the same.
    frame_of = np.array([0, 1, 2])
    pairs = np.array([[1, 2, 0.8]])
    together, apart = np.array([0, 0, 0]), np.array([0, 1, 1])
    assert labelling_objective(together, frame_of, pairs, -0.1, 3) == labelling_objective(
        apart, frame_of, pairs, -0.1, 3)
    assert cut_unattracted(together, frame_of, pairs, 3).tolist() == [0, 1, 1]
    assert cut_unattracted(apart, frame_of, pairs, 3).tolist() == [0, 1, 1]
    assert cut_unattracted(np.array([-1, 0, 0]), frame_of, pairs, 3).tolist() == [-1, 0, 0]
