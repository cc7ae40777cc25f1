"""Pair similarity by neural message passing over the detection graph (thesis 4.2.2).

Nodes are detections, edges the candidate pairs within the model's own gap. Node and edge
features are embedded by MLPs; each of ``steps`` iterations updates every edge from its
two detections, its current and its initial embedding (eq. 4.1), then every detection
from the messages of its edges to past and to future frames, aggregated separately
(time-aware, eq. 4.3–4.4), and classifies the edges (same object or not). With no images
and offline windows, only geometry and motion enter, and there are no track nodes
(eq. 4.2, 4.5–4.7 need an online tracker's tracks). Aggregation is the mean, not the
sum: crowds differ between sequences, and a sum would shift with their density.

Scoring runs in numpy (sparse sums for the aggregation), so tracking needs no torch: its
import alone takes longer than tracking a 180-frame sequence. torch is only needed to train
(``pip install "qvision[torch]"``). The weights ship in ``data/nmp_similarity.npz``
(numpy arrays and a JSON card, no pickles) and are trained by ``benchmarks/train_nmp.py``;
``.pt`` files of torch's format still load where torch is installed.

No feature reads the detector's confidence: detectors differ in what their scores mean (all
equal, absent, mis-calibrated), and a model that leans on one detector's scores fails on
the next (the development matrix, :mod:`.conditions`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError
from qvision.files import write_atomic
from qvision.lazy import optional_module

from .features import FEATURES, candidate_pairs, pair_features
from .motchallenge import MOTData

__all__ = ["NMPSimilarity", "graph_features", "NODE_FEATURES", "EDGE_FEATURES",
           "DEFAULT_NMP_PATH", "default_nmp"]

NODE_FEATURES = ("log_height", "aspect", "vx", "vy", "vh")
EDGE_FEATURES = FEATURES + ("dx", "dy", "log_height_ratio", "velocity_difference")
DEFAULT_NMP_PATH = Path(__file__).with_name("data") / "nmp_similarity.npz"


def _torch():
    return optional_module("torch", "the NMP similarity", "torch")


def graph_features(data: MOTData, max_gap: int, velocity: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Node features ``(N, 5)``, edge ends ``a < b`` and edge features ``(m, 9)``.

    Lengths are in box heights (a sequence's scale does not matter): velocities per frame
    over the height, the displacement of the later box's centre, the log height ratio, and
    the norm of the velocity difference; plus the logistic model's pair features.
    """
    from .motion import motion_tracker, to_cxcywh, track_velocities

    if velocity is None:
        velocity = track_velocities(data, motion_tracker(data))
    a, b = candidate_pairs(data.frames, max_gap)
    height = np.maximum(data.boxes[:, 3], 1e-6)
    scaled_velocity = velocity[:, [0, 1, 3]] / height[:, None]
    nodes = np.column_stack([np.log(height / np.median(height)) if len(height) else height,
                             data.boxes[:, 2] / height, scaled_velocity])
    centre = to_cxcywh(data.boxes)[:, :2]
    mean_height = (height[a] + height[b]) / 2
    edges = np.column_stack([
        pair_features(data, a, b, max_gap, velocity),
        (centre[b] - centre[a]) / mean_height[:, None],
        np.log(height[b] / height[a]),
        np.linalg.norm(scaled_velocity[a] - scaled_velocity[b], axis=1)])
    return nodes, a, b, edges


def _network(torch, hidden: int, steps: int):
    nn = torch.nn

    def mlp(inputs: int, outputs: int) -> nn.Module:
        return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))

    class MessagePassing(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.node_encoder = nn.Sequential(mlp(len(NODE_FEATURES), hidden), nn.ReLU())
            self.edge_encoder = nn.Sequential(mlp(len(EDGE_FEATURES), hidden), nn.ReLU())
            self.edge_update = nn.Sequential(mlp(4 * hidden, hidden), nn.ReLU())     # eq. 4.1
            self.past_message = nn.Sequential(mlp(3 * hidden, hidden), nn.ReLU())    # eq. 4.3
            self.future_message = nn.Sequential(mlp(3 * hidden, hidden), nn.ReLU())
            self.node_update = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU())  # eq. 4.4
            self.classifier = mlp(hidden, 1)

        def forward(self, nodes, edges, a, b):
            """Edge logits after every iteration, ``(steps, m)``."""
            n = nodes.shape[0]
            ones = torch.ones(len(a), 1)
            past_count = torch.zeros(n, 1).index_add_(0, b, ones).clamp_(min=1)
            future_count = torch.zeros(n, 1).index_add_(0, a, ones).clamp_(min=1)
            node0, edge0 = self.node_encoder(nodes), self.edge_encoder(edges)
            node, edge, logits = node0, edge0, []
            for _ in range(steps):
                edge = self.edge_update(torch.cat([node[a], node[b], edge, edge0], 1))
                # edge a -> b is a past edge of b and a future edge of a
                past = self.past_message(torch.cat([edge, node[b], node0[b]], 1))
                future = self.future_message(torch.cat([edge, node[a], node0[a]], 1))
                past = torch.zeros(n, hidden).index_add_(0, b, past) / past_count
                future = torch.zeros(n, hidden).index_add_(0, a, future) / future_count
                node = self.node_update(torch.cat([past, future], 1))
                logits.append(self.classifier(edge)[:, 0])
            return torch.stack(logits)

    return MessagePassing()


@dataclass
class NMPSimilarity:
    """A trained message-passing edge classifier; ``score = 2·p(same object) − 1``.

    ``state`` holds the network weights (numpy arrays), ``mean``/``scale`` the feature
    normalisation of the training data, ``max_gap`` the graph's reach in frames.
    """

    state: dict[str, np.ndarray]
    node_mean: list[float]
    node_scale: list[float]
    edge_mean: list[float]
    edge_scale: list[float]
    max_gap: int
    hidden: int = 32
    steps: int = 4
    trained_on: list[str] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)

    def _net(self):
        torch = _torch()
        net = _network(torch, self.hidden, self.steps)
        net.load_state_dict({key: torch.as_tensor(value) for key, value in self.state.items()})
        return torch, net.eval()

    def edge_probability(self, data: MOTData, velocity: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Edge ends ``a, b`` within ``max_gap`` and ``p(same object)`` of each."""
        nodes, a, b, edges = graph_features(data, self.max_gap, velocity)
        if not len(a):
            return a, b, np.zeros(0)
        return a, b, 1.0 / (1.0 + np.exp(-self.logits(nodes, edges, a, b)))

    def logits(self, nodes: np.ndarray, edges: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The last iteration's edge logits, computed in numpy (the network of
        :func:`_network`, float32 as torch computes it)."""
        import scipy.sparse as sp

        w = {key: np.asarray(value, dtype=np.float32) for key, value in self.state.items()}

        def linear(name: str, x: np.ndarray) -> np.ndarray:
            return x @ w[f"{name}.weight"].T + w[f"{name}.bias"]

        def mlp(name: str, x: np.ndarray) -> np.ndarray:  # Linear, ReLU, Linear
            return linear(f"{name}.2", np.maximum(linear(f"{name}.0", x), 0))

        def layer(name: str, x: np.ndarray) -> np.ndarray:  # an MLP followed by ReLU
            return np.maximum(mlp(f"{name}.0", x), 0)

        n, m = len(nodes), len(a)
        nodes = ((nodes - self.node_mean) / self.node_scale).astype(np.float32)
        edges = ((edges - self.edge_mean) / self.edge_scale).astype(np.float32)
        ones = np.ones(m, dtype=np.float32)
        # mean over a node's past (edges ending there) and future (edges starting there) edges
        into = sp.csr_matrix((ones, (b, np.arange(m))), shape=(n, m))
        out_of = sp.csr_matrix((ones, (a, np.arange(m))), shape=(n, m))
        into = sp.diags(1 / np.maximum(np.asarray(into.sum(1)).ravel(), 1)).astype(np.float32) @ into
        out_of = sp.diags(1 / np.maximum(np.asarray(out_of.sum(1)).ravel(), 1)).astype(np.float32) @ out_of
        node0, edge0 = layer("node_encoder", nodes), layer("edge_encoder", edges)
        node, edge = node0, edge0
        for _ in range(self.steps):
            edge = layer("edge_update", np.hstack([node[a], node[b], edge, edge0]))
            past = into @ layer("past_message", np.hstack([edge, node[b], node0[b]]))
            future = out_of @ layer("future_message", np.hstack([edge, node[a], node0[a]]))
            node = np.maximum(linear("node_update.0", np.hstack([past, future])), 0)
        return mlp("classifier", edge)[:, 0].astype(np.float64)

    def similarity(self, data: MOTData, max_gap: int | None = None,
                   velocity: np.ndarray | None = None) -> np.ndarray:
        """``(m, 3)`` rows ``(a, b, score)`` for every pair within ``max_gap`` frames
        (at most the model's own gap: the graph it was trained on)."""
        max_gap = self.max_gap if max_gap is None else max_gap
        if max_gap > self.max_gap:
            raise ValidationError("max_gap", f"is {max_gap}, beyond the NMP model's {self.max_gap}",
                                  f"use --max-gap <= {self.max_gap} or retrain with a larger gap")
        a, b, p = self.edge_probability(data, velocity)
        near = data.frames[b] - data.frames[a] <= max_gap
        return np.column_stack([a[near], b[near], 2 * p[near] - 1])

    def _tensors(self, torch, nodes, edges, a, b):
        nodes = (nodes - self.node_mean) / self.node_scale
        edges = (edges - self.edge_mean) / self.edge_scale
        return (torch.as_tensor(nodes, dtype=torch.float32), torch.as_tensor(edges, dtype=torch.float32),
                torch.as_tensor(a), torch.as_tensor(b))

    @classmethod
    def train(cls, sequences: dict[str, MOTData], *, max_gap: int = 5, hidden: int = 32,
              steps: int = 4, epochs: int = 40, learning_rate: float = 3e-3, seed: int = 0,
              progress: bool = False) -> "NMPSimilarity":
        """Fit on labelled detections (ids >= 0 are objects; −1 never matches).

        Deterministic on the CPU for a given seed, from one run to the next (torch's
        deterministic algorithms are on while training): one graph per sequence, visited in a
        seeded order, Adam, class-balanced binary cross-entropy on the logits of every
        iteration (the thesis' deep supervision).
        """
        torch = _torch()
        deterministic = torch.are_deterministic_algorithms_enabled()
        torch.use_deterministic_algorithms(True)  # the scatter in backward, across runs
        try:
            return cls._train(torch, sequences, max_gap, hidden, steps, epochs, learning_rate,
                              seed, progress)
        finally:
            torch.use_deterministic_algorithms(deterministic)

    @classmethod
    def _train(cls, torch, sequences, max_gap, hidden, steps, epochs, learning_rate, seed,
               progress) -> "NMPSimilarity":
        torch.manual_seed(seed)
        graphs = []
        for data in sequences.values():
            nodes, a, b, edges = graph_features(data, max_gap)
            same = (data.ids[a] == data.ids[b]) & (data.ids[a] >= 0)
            graphs.append((nodes, a, b, edges, same))
        if not graphs:
            raise ValidationError("sequences", "is empty", "give at least one labelled sequence")
        all_edges = np.vstack([g[3] for g in graphs])
        all_nodes = np.vstack([g[0] for g in graphs])
        labels = np.concatenate([g[4] for g in graphs])
        if labels.all() or not labels.any():
            raise ValidationError("sequences", "give pairs of only one class",
                                  "train on sequences with several objects and ids")
        model = cls({}, all_nodes.mean(0).tolist(), (all_nodes.std(0) + 1e-9).tolist(),
                    all_edges.mean(0).tolist(), (all_edges.std(0) + 1e-9).tolist(),
                    int(max_gap), int(hidden), int(steps), sorted(sequences))
        net = _network(torch, hidden, steps)
        optimiser = torch.optim.Adam(net.parameters(), lr=learning_rate)
        schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, epochs * len(graphs))
        positive_weight = torch.tensor(float((~labels).sum() / labels.sum()))
        tensors = [(*model._tensors(torch, n, e, a, b), torch.as_tensor(y, dtype=torch.float32))
                   for n, a, b, e, y in graphs]
        order_rng = np.random.default_rng(seed)
        epoch_range = range(epochs)
        if progress:
            from qvision.progress import progress_bar
            epoch_range = progress_bar(epoch_range, desc="training NMP", unit="epoch")
        for _ in epoch_range:
            for index in order_rng.permutation(len(tensors)):
                nodes, edges, a, b, y = tensors[index]
                logits = net(nodes, edges, a, b)
                loss = torch.nn.functional.binary_cross_entropy_with_logits(
                    logits, y.expand_as(logits), pos_weight=positive_weight)
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                schedule.step()
        model.state = {key: value.detach().numpy().copy() for key, value in net.state_dict().items()}
        predicted = np.concatenate([model.edge_probability(data)[2] for data in sequences.values()])
        model.metrics = {"train_pairs": int(len(labels)), "positive_pairs": int(labels.sum()),
                         "train_accuracy": float(np.mean((predicted > 0.5) == labels)),
                         "epochs": int(epochs), "seed": int(seed)}
        return model

    def save(self, path: str | Path) -> Path:
        """Write the weights and the card fields: ``.npz`` (numpy arrays and the card as
        JSON text; no torch needed to read it) or, for a ``.pt`` path, torch's format."""
        path = Path(path)
        fields = {key: getattr(self, key) for key in self.__dataclass_fields__ if key != "state"}
        if path.suffix == ".pt":
            torch = _torch()
            saved = {"state": {k: torch.as_tensor(v) for k, v in self.state.items()}, "fields": fields}
            write_atomic(path, lambda temporary: torch.save(saved, temporary), suffix=".pt")
            return path
        arrays = {f"state/{key}": np.asarray(value) for key, value in self.state.items()}

        def write(temporary):
            with open(temporary, "wb") as handle:  # a file object: savez adds no suffix
                np.savez(handle, fields=np.array(json.dumps(fields)), **arrays)

        write_atomic(path, write, suffix=".npz")  # a kill keeps the old file
        return path

    @classmethod
    def load(cls, path: str | Path) -> "NMPSimilarity":
        path = Path(path)
        if not path.is_file():
            raise ValidationError("model", f"{path} is not a file",
                                  "train one with NMPSimilarity.train(...).save(path)")
        try:
            if path.suffix == ".pt":
                torch = _torch()
                saved = torch.load(path, weights_only=True)  # no pickled code runs
                state, fields = {k: v.numpy() for k, v in saved["state"].items()}, saved["fields"]
            else:
                with np.load(path, allow_pickle=False) as saved:  # no pickled code runs
                    fields = json.loads(str(saved["fields"]))
                    state = {k.split("/", 1)[1]: saved[k] for k in saved.files if k.startswith("state/")}
            model = cls(state, **fields)
            model._check_shapes()
        except MissingDependencyError:
            raise
        except Exception as error:  # numpy, json and torch raise several kinds for a foreign file
            raise ValidationError("model", f"{path} is not an NMP model this qvision can read "
                                  f"({type(error).__name__}: {str(error)[:200]})",
                                  "give a file written by NMPSimilarity.save") from None
        return model

    def _check_shapes(self) -> None:
        """The weights fit the network and this qvision's features (else a clear error)."""
        if len(self.node_mean) != len(NODE_FEATURES) or len(self.edge_mean) != len(EDGE_FEATURES):
            raise ValueError(f"the model has {len(self.node_mean)} node and {len(self.edge_mean)} edge "
                             f"features; this qvision computes {len(NODE_FEATURES)} and {len(EDGE_FEATURES)}")
        nodes = np.zeros((2, len(NODE_FEATURES)))
        edges = np.zeros((1, len(EDGE_FEATURES)))
        self.logits(nodes, edges, np.array([0]), np.array([1]))


def default_nmp() -> NMPSimilarity:
    """The shipped NMP model (see ``benchmarks/train_nmp.py`` and its model card)."""
    return NMPSimilarity.load(DEFAULT_NMP_PATH)
