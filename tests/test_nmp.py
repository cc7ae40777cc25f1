"""The message-passing similarity (thesis 4.2.2) and the synthetic walkers it also learns from."""

import subprocess
import sys

import numpy as np
import pytest

from qvision.errors import MissingDependencyError, ValidationError
from qvision.problems.mot import MOTData, default_model
from qvision.problems.mot.features import candidate_pairs, pair_features
from qvision.problems.mot.nmp import (
    DEFAULT_NMP_PATH,
    NMPSimilarity,
    default_nmp,
    graph_features,
)
from qvision.problems.mot.walkers import walker_sequence

try:
    import torch
except ImportError:  # scoring needs no torch; training and .pt files do
    torch = None
needs_torch = pytest.mark.skipif(torch is None, reason="torch is not installed")


def _clean(seed, **kw):
    return walker_sequence(seed=seed, drop_rate=0, stretches=0, jitter=0, false_positives=0,
                           occlusion=1.0, **kw)


def test_walkers_are_seeded_and_their_detector_only_removes_or_adds_boxes():
    """Same seed, same sequence; the noisy detections' true boxes are the clean boxes of
    the same person and frame moved by the jitter only, and the drop share is near the asked one."""
    a, b = walker_sequence(seed=3), walker_sequence(seed=3)
    np.testing.assert_array_equal(a.boxes, b.boxes)
    clean = _clean(3)
    noisy = walker_sequence(seed=3, jitter=0, stretches=0, occlusion=1.0, drop_rate=0.3, false_positives=0)
    key = lambda d: {(int(f), int(i)): box for f, i, box in zip(d.frames, d.ids, d.boxes)}  # noqa: E731
    clean_boxes, noisy_boxes = key(clean), key(noisy)
    assert set(noisy_boxes) < set(clean_boxes)
    assert all(np.allclose(noisy_boxes[k], clean_boxes[k]) for k in noisy_boxes)
    assert 0.2 < 1 - len(noisy) / len(clean) < 0.4
    with_fp = walker_sequence(seed=3, false_positives=0.1)
    assert 0.03 < np.mean(with_fp.ids == -1) < 0.12
    assert np.all(np.diff(with_fp.frames) >= 0)


def test_walkers_hide_people_behind_nearer_ones():
    """No detection is covered by more than ``occlusion`` of its area by a nearer person's
    clean box in the same frame (checked pair by pair, independently of the generator)."""
    seed = 5
    clean = _clean(seed, people=15)
    seen = walker_sequence(seed=seed, people=15, drop_rate=0, stretches=0, jitter=0,
                           false_positives=0, occlusion=0.5)
    assert len(seen) < len(clean)
    for f, i, box in zip(seen.frames, seen.ids, seen.boxes):
        others = (clean.frames == f) & (clean.ids != i)
        for other in clean.boxes[others]:
            if other[1] + other[3] > box[1] + box[3]:  # its feet are lower: it is nearer
                w = min(box[0] + box[2], other[0] + other[2]) - max(box[0], other[0])
                h = min(box[1] + box[3], other[1] + other[3]) - max(box[1], other[1])
                assert max(w, 0) * max(h, 0) / (box[2] * box[3]) <= 0.5 + 1e-9


def test_walkers_refuse_bad_settings():
    for kwargs in ({"drop_rate": 1.5}, {"occlusion": -0.1}, {"frames": 0}, {"speed": -1.0}):
        with pytest.raises(ValidationError):
            walker_sequence(**kwargs)


def _numpy_forward(model, nodes, edges, a, b):
    """The network written out again in numpy from the stored weights (eq. 4.1, 4.3, 4.4)."""
    w = model.state
    relu = lambda x: np.maximum(x, 0)  # noqa: E731

    def mlp(name, x, last_relu=True):
        x = relu(x @ w[f"{name}.0.weight"].T + w[f"{name}.0.bias"]) if f"{name}.0.weight" in w else \
            relu(x @ w[f"{name}.0.0.weight"].T + w[f"{name}.0.0.bias"])
        prefix = f"{name}.2" if f"{name}.2.weight" in w else f"{name}.0.2"
        x = x @ w[f"{prefix}.weight"].T + w[f"{prefix}.bias"]
        return relu(x) if last_relu else x

    nodes = (nodes - model.node_mean) / model.node_scale
    edges = (edges - model.edge_mean) / model.edge_scale
    node0, edge0 = mlp("node_encoder", nodes), mlp("edge_encoder", edges)
    node, edge = node0, edge0
    n = len(nodes)
    for _ in range(model.steps):
        edge = mlp("edge_update", np.hstack([node[a], node[b], edge, edge0]))
        past = mlp("past_message", np.hstack([edge, node[b], node0[b]]))
        future = mlp("future_message", np.hstack([edge, node[a], node0[a]]))
        past_sum, future_sum = np.zeros((n, model.hidden)), np.zeros((n, model.hidden))
        for k in range(len(a)):  # a plain loop: the scatter the network vectorises
            past_sum[b[k]] += past[k]
            future_sum[a[k]] += future[k]
        past_sum /= np.maximum(np.bincount(b, minlength=n), 1)[:, None]
        future_sum /= np.maximum(np.bincount(a, minlength=n), 1)[:, None]
        node = relu(np.hstack([past_sum, future_sum]) @ w["node_update.0.weight"].T + w["node_update.0.bias"])
    logits = mlp("classifier", edge, last_relu=False)[:, 0]
    return 1 / (1 + np.exp(-logits))


def test_shipped_nmp_equals_the_network_written_out_in_numpy():
    """The shipped scorer (numpy, sparse means) against the loop written out here."""
    model = default_nmp()
    data = walker_sequence(seed=11, frames=30, people=6)
    nodes, a, b, edges = graph_features(data, model.max_gap)
    a2, b2, p = model.edge_probability(data)
    np.testing.assert_array_equal(a, a2)
    np.testing.assert_allclose(p, _numpy_forward(model, nodes, edges, a, b), atol=2e-5)


@needs_torch
def test_shipped_nmp_scores_as_the_torch_network_it_was_trained_as():
    model = default_nmp()
    data = walker_sequence(seed=13, frames=40, people=8)
    nodes, a, b, edges = graph_features(data, model.max_gap)
    torch_, net = model._net()
    with torch.no_grad():
        logits = net(*model._tensors(torch_, nodes, edges, a, b))[-1].double().numpy()
    np.testing.assert_allclose(model.logits(nodes, edges, a, b), logits, atol=1e-4)


def test_no_feature_reads_the_confidence():
    """Scores do not move when every confidence is changed (constant, absent, random)."""
    model = default_nmp()
    data = walker_sequence(seed=14, frames=40, people=8)
    base = model.similarity(data, 3)[:, 2]
    rng = np.random.default_rng(0)
    for conf in (np.full(len(data), 0.5), np.full(len(data), -1.0), rng.random(len(data))):
        other = MOTData(data.frames, data.ids, data.boxes, conf)
        np.testing.assert_array_equal(model.similarity(other, 3)[:, 2], base)
        np.testing.assert_array_equal(default_model().similarity(other, 3)[:, 2],
                                      default_model().similarity(data, 3)[:, 2])


def test_nmp_scores_do_not_depend_on_the_order_of_detections_in_a_frame():
    model = default_nmp()
    data = walker_sequence(seed=12, frames=40, people=8)
    rng = np.random.default_rng(0)
    order = np.lexsort((rng.random(len(data)), data.frames))  # shuffled within frames
    shuffled = MOTData(data.frames[order], data.ids[order], data.boxes[order], data.conf[order])
    first = {(int(a), int(b)): s for a, b, s in model.similarity(data, 3)}
    second = model.similarity(shuffled, 3)
    moved = {(int(order[int(a)]), int(order[int(b)])): s for a, b, s in second}
    moved = {tuple(sorted(k)): s for k, s in moved.items()}
    assert set(moved) == set(first)
    np.testing.assert_allclose([moved[k] for k in first], list(first.values()), atol=1e-5)


def test_shipped_nmp_separates_pairs_better_than_the_logistic_model_on_unseen_walkers():
    """On walker seeds no training or development used, the message-passing model's pair
    accuracy beats the logistic model's (the second model is the independent reference)."""
    nmp, logistic = default_nmp(), default_model()
    for seed in (300, 301):
        data = walker_sequence(seed=seed, people=12)
        a, b = candidate_pairs(data.frames, 3)
        same = (data.ids[a] == data.ids[b]) & (data.ids[a] >= 0)
        logistic_accuracy = np.mean((logistic.score(pair_features(data, a, b, logistic.max_gap)) > 0) == same)
        triples = nmp.similarity(data, 3)
        np.testing.assert_array_equal(triples[:, 0], a)
        nmp_accuracy = np.mean((triples[:, 2] > 0) == same)
        assert nmp_accuracy > logistic_accuracy and nmp_accuracy > 0.98


@pytest.mark.slow
@needs_torch
def test_training_is_deterministic_across_runs_and_learns(tmp_path):
    """The same seed gives the same weights bit for bit here and in another process, and
    the model separates a held-out walker sequence's pairs."""
    make = ("from qvision.problems.mot.walkers import walker_sequence\n"
            "from qvision.problems.mot.nmp import NMPSimilarity\n"
            "sequences = {f'walkers {s}': walker_sequence(seed=s, frames=40, people=6) for s in range(3)}\n"
            "model = NMPSimilarity.train(sequences, hidden=8, steps=2, epochs=40, seed=1)\n")
    scope = {}
    exec(make, scope)
    first = scope["model"]
    done = subprocess.run([sys.executable, "-c", make + f"model.save({str(tmp_path / 'm.pt')!r})"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    second = NMPSimilarity.load(tmp_path / "m.pt")
    for key in first.state:
        np.testing.assert_array_equal(first.state[key], second.state[key])
    held_out = walker_sequence(seed=50, frames=40, people=6)
    a, b, p = first.edge_probability(held_out)
    same = (held_out.ids[a] == held_out.ids[b]) & (held_out.ids[a] >= 0)
    balanced = (np.mean(p[same] > 0.5) + np.mean(p[~same] <= 0.5)) / 2
    assert balanced > 0.9
    np.testing.assert_array_equal(second.edge_probability(held_out)[2], p)
    assert second.trained_on == sorted(scope["sequences"])
    third = NMPSimilarity.load(first.save(tmp_path / "m.npz"))  # numpy's format: the same model
    np.testing.assert_array_equal(third.edge_probability(held_out)[2], p)
    assert third.metrics == first.metrics
    assert not torch.are_deterministic_algorithms_enabled()  # restored after training


def test_bad_models_and_gaps_are_refused(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    (tmp_path / "junk.npz").write_bytes(b"not a numpy file")
    np.savez(tmp_path / "foreign.npz", x=np.zeros(3))
    (tmp_path / "model.json").write_text("{}")
    paths = [tmp_path / "junk.npz", tmp_path / "foreign.npz", tmp_path / "missing.pt", tmp_path]
    for path in paths + ([tmp_path / "junk.pt"] if torch is not None else []):
        with pytest.raises(ValidationError, match="model"):
            NMPSimilarity.load(path)
    model = default_nmp()
    with pytest.raises(ValidationError, match="max_gap"):
        model.similarity(walker_sequence(seed=1, frames=10), model.max_gap + 1)
    with pytest.raises(ValidationError, match="sequences"):
        NMPSimilarity.train({})


def test_scoring_needs_no_torch_and_training_names_it(monkeypatch, tmp_path):
    from qvision.problems.mot import nmp

    monkeypatch.setitem(sys.modules, "torch", None)
    model = nmp.NMPSimilarity.load(DEFAULT_NMP_PATH)
    assert len(model.similarity(walker_sequence(seed=2, frames=20), 3))
    with pytest.raises(MissingDependencyError, match="torch"):
        nmp.NMPSimilarity.train({"w": walker_sequence(seed=2, frames=20)})
    (tmp_path / "m.pt").write_bytes(b"x")
    with pytest.raises(MissingDependencyError, match="torch"):
        nmp.NMPSimilarity.load(tmp_path / "m.pt")


def test_model_card_ships_beside_the_weights():
    card = DEFAULT_NMP_PATH.with_suffix(".md").read_text()
    model = default_nmp()
    assert "TUD-Stadtmitte" in card and "walkers" in card
    assert model.trained_on and all(source in card for source in model.trained_on)
    assert not any("Stadtmitte" in source for source in model.trained_on)
    assert f"{model.metrics['train_pairs']}" in card


@pytest.mark.slow
def test_cli_track_with_the_nmp_model_and_a_broken_model_file(tmp_path):
    pytest.importorskip("pyscipopt")
    pytest.importorskip("motmetrics")
    run = lambda *args: subprocess.run([sys.executable, "-m", "qvision.cli", *args],  # noqa: E731
                                       capture_output=True, text=True, timeout=600)
    seq = tmp_path / "TUD-Campus"
    assert run("sample", "TUD-Campus", "--out", str(seq)).returncode == 0
    done = run("track", str(seq), "--model", "nmp", "--no-fill")
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip().splitlines()[-1].split()
    scores = dict(zip(line[::2], map(float, line[1::2])))
    motion = run("track", str(seq), "--baseline", "motion", "--no-fill").stdout.strip().splitlines()[-1].split()
    assert scores["IDF1"] > dict(zip(motion[::2], map(float, motion[1::2])))["IDF1"]
    (tmp_path / "bad.npz").write_bytes(b"\x00" * 10)
    for model in (str(tmp_path / "bad.npz"), "nmpp"):
        done = run("track", str(seq), "--model", model)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert "model" in done.stderr and len(done.stderr.strip().splitlines()) == 1
