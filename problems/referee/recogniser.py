"""The light recogniser of thesis 3.3 on keypoints: a per-frame encoder of normalised
keypoints in MobileNet's place, a GRU of 64 units, two dense layers each after dropout,
class logits. Trained as the thesis trains it: Adam at 5e-4, a plateau schedule, early
stopping on a validation split of other performers; 15-frame windows from a random start
when training and from frame 10 when testing. Mirroring a sample (image x flipped, left
and right joints swapped, the mirrored class) doubles the training data.

Everything here needs torch (the ``torch`` extra); importing the module does not.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qvision.errors import ValidationError
from qvision.lazy import optional_module

from .body import MIRRORED_JOINTS
from .signals import NUM_CLASSES, direction_of, gesture_of, mirror_class
from .views import IMAGE

__all__ = ["WINDOW", "TEST_START", "normalise", "windows", "Recogniser", "TrainingSettings",
           "train", "load_recogniser", "shipped_recogniser", "accuracy_report"]

WINDOW = 15      # frames the recogniser sees (1 s)
TEST_START = 10  # where a test window starts in a 60-frame sample
FEATURES = 17 * 3
_SHIPPED = Path(__file__).with_name("data") / "recogniser.npz"


def _torch():
    return optional_module("torch", "the referee recogniser", "torch")


def normalise(keypoints: np.ndarray) -> np.ndarray:
    """Per window, keypoints ``(..., frames, 17, 3)`` centred on the body and scaled by its
    torso, so distance and image position drop out: ``(..., frames, 51)``. Missing joints
    (confidence 0) stay 0."""
    k = np.asarray(keypoints, dtype=np.float32)
    xy, conf = k[..., :2], k[..., 2:3]
    seen = conf > 0
    weight = conf * seen
    total = weight.sum(axis=(-3, -2), keepdims=True)
    centre = (xy * weight).sum(axis=(-3, -2), keepdims=True) / np.maximum(total, 1e-6)
    torso_top = xy[..., [5, 6], :].mean(axis=-2)
    torso_bottom = xy[..., [11, 12], :].mean(axis=-2)
    both = seen[..., [5, 6, 11, 12], 0].all(axis=-1)
    length = np.linalg.norm(torso_top - torso_bottom, axis=-1)
    counted = np.maximum(both.sum(axis=-1), 1)
    scale = (length * both).sum(axis=-1) / counted
    scale = np.where(scale > 1.0, scale, IMAGE[1] / 8)[..., None, None, None]  # no torso seen: a guess
    out = np.where(seen, (xy - centre) / scale, 0.0)
    out = np.concatenate([out, conf], axis=-1)
    return out.reshape(*out.shape[:-2], FEATURES).astype(np.float32)


def windows(keypoints: np.ndarray, starts) -> np.ndarray:
    """The ``WINDOW``-frame windows of samples ``(N, frames, 17, 3)`` starting at ``starts``
    (one per sample, or one for all), normalised: ``(N, WINDOW, 51)``."""
    k = np.asarray(keypoints)
    starts = np.broadcast_to(np.asarray(starts, dtype=np.int64), (len(k),))
    if (starts < 0).any() or (starts + WINDOW > k.shape[1]).any():
        raise ValidationError("starts", f"leave a window outside the {k.shape[1]} frames",
                              f"start between 0 and {k.shape[1] - WINDOW}")
    index = starts[:, None] + np.arange(WINDOW)[None, :]
    return normalise(k[np.arange(len(k))[:, None], index])


def mirrored(keypoints: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples seen in a mirror: x flipped, left and right joints swapped, mirrored class."""
    k = np.array(keypoints[..., MIRRORED_JOINTS, :], copy=True)
    seen = k[..., 2] > 0
    k[..., 0] = np.where(seen, IMAGE[0] - k[..., 0], 0.0)
    return k, mirror_class(labels)


def _network(torch, hidden: int = 64, dropout: float = 0.3):
    nn = torch.nn

    class Network(nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder = nn.Sequential(nn.Linear(FEATURES, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU())
            self.gru = nn.GRU(64, hidden, batch_first=True)
            self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(hidden, 64), nn.ReLU(),
                                      nn.Dropout(dropout), nn.Linear(64, NUM_CLASSES))

        def forward(self, x):
            _, last = self.gru(self.encoder(x))
            return self.head(last[-1])

    return Network()


@dataclass
class Recogniser:
    """A trained recogniser: per-window class probabilities.

    ``state`` holds the network's weights as numpy arrays (what is saved); ``info`` what it
    was trained on and how it did on validation.
    """

    state: dict[str, np.ndarray]
    info: dict[str, Any] = field(default_factory=dict)

    def _module(self):
        torch = _torch()
        if getattr(self, "_cached", None) is None:
            net = _network(torch)
            net.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in self.state.items()})
            net.eval()
            self._cached = net
        return self._cached

    def probabilities(self, window_features: np.ndarray, batch: int = 4096) -> np.ndarray:
        """Class probabilities ``(N, classes)`` of normalised windows ``(N, WINDOW, 51)``."""
        torch = _torch()
        x = np.asarray(window_features, dtype=np.float32)
        if x.ndim != 3 or x.shape[2] != FEATURES:
            raise ValidationError("windows", f"have shape {x.shape}, expected (N, frames, {FEATURES})",
                                  "pass recogniser.windows(keypoints, starts)")
        net = self._module()
        out = []
        with torch.no_grad():
            for i in range(0, len(x), batch):
                out.append(torch.softmax(net(torch.from_numpy(x[i:i + batch])), dim=1).numpy())
        return np.concatenate(out) if out else np.zeros((0, NUM_CLASSES), dtype=np.float32)

    def predict_samples(self, keypoints: np.ndarray, start: int = TEST_START) -> np.ndarray:
        """Class probabilities of 60-frame samples, from the window at ``start``."""
        return self.probabilities(windows(keypoints, start))

    def save(self, path) -> Path:
        """Write the weights and info as one ``.npz`` (atomically)."""
        import json

        from qvision.files import write_atomic

        def write(temporary: str) -> None:
            with open(temporary, "wb") as out:
                np.savez_compressed(out, __info__=np.array(json.dumps(self.info)),
                                    **{k.replace(".", "/"): v for k, v in self.state.items()})

        path = Path(path)
        write_atomic(path, write)
        return path


def load_recogniser(path) -> Recogniser:
    """A recogniser saved with :meth:`Recogniser.save`."""
    import json

    path = Path(path)
    if not path.is_file():
        raise ValidationError("recogniser", f"{path} does not exist", "give a file written by Recogniser.save")
    try:
        with np.load(path, allow_pickle=False) as data:
            info = json.loads(str(data["__info__"]))
            state = {k.replace("/", "."): data[k] for k in data.files if k != "__info__"}
    except (OSError, ValueError, KeyError) as error:
        raise ValidationError("recogniser", f"{path} is not a recogniser file ({error})",
                              "give a file written by Recogniser.save") from None
    return Recogniser(state, info)


def shipped_recogniser() -> Recogniser:
    """The recogniser shipped with qvision (see ``data/recogniser.md``, its model card)."""
    return load_recogniser(_SHIPPED)


@dataclass(frozen=True)
class TrainingSettings:
    """The thesis' schedule (3.3): Adam 5e-4, at most 40 epochs, plateau schedule, early
    stopping after 15 epochs without a better validation loss."""

    learning_rate: float = 5e-4
    epochs: int = 40
    patience: int = 15
    plateau_patience: int = 5
    batch: int = 64
    dropout: float = 0.3
    seed: int = 0
    mirror: bool = True


def train(train_samples, validation_samples, settings: TrainingSettings = TrainingSettings(),
          progress: bool = False) -> Recogniser:
    """Fit a recogniser on ``train_samples`` (:class:`~.generator.RefereeSamples`), keeping
    the epoch with the lowest loss on ``validation_samples`` (other performers).
    Deterministic on CPU for a given seed."""
    torch = _torch()
    if len(train_samples) == 0 or len(validation_samples) == 0:
        raise ValidationError("samples", "are empty", "give training and validation samples")
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    keypoints, labels = train_samples.keypoints, train_samples.label
    if settings.mirror:
        mk, ml = mirrored(keypoints, labels)
        keypoints, labels = np.concatenate([keypoints, mk]), np.concatenate([labels, ml])
    frames = keypoints.shape[1]
    val_x = torch.from_numpy(windows(validation_samples.keypoints, TEST_START))
    val_y = torch.from_numpy(validation_samples.label)
    net = _network(torch, dropout=settings.dropout)
    optimiser = torch.optim.Adam(net.parameters(), lr=settings.learning_rate)
    schedule = torch.optim.lr_scheduler.ReduceLROnPlateau(optimiser, patience=settings.plateau_patience, factor=0.5)
    loss_of = torch.nn.CrossEntropyLoss()
    best, best_state, waited, history = np.inf, None, 0, []
    for epoch in range(settings.epochs):
        net.train()
        starts = rng.integers(0, frames - WINDOW + 1, size=len(labels))
        x = torch.from_numpy(windows(keypoints, starts))
        y = torch.from_numpy(labels)
        order = torch.from_numpy(rng.permutation(len(labels)))
        for i in range(0, len(order), settings.batch):
            pick = order[i:i + settings.batch]
            optimiser.zero_grad()
            loss = loss_of(net(x[pick]), y[pick])
            loss.backward()
            optimiser.step()
        net.eval()
        with torch.no_grad():
            logits = net(val_x)
            val_loss = float(loss_of(logits, val_y))
            val_acc = float((logits.argmax(dim=1) == val_y).float().mean())
        schedule.step(val_loss)
        history.append({"epoch": epoch, "validation_loss": round(val_loss, 4), "validation_accuracy": round(val_acc, 4)})
        if progress:
            print(f"epoch {epoch}: validation loss {val_loss:.3f}, accuracy {val_acc:.3f}")
        if val_loss < best - 1e-6:
            best, best_state, waited = val_loss, copy.deepcopy(net.state_dict()), 0
        else:
            waited += 1
            if waited >= settings.patience:
                break
    state = {k: v.detach().numpy().copy() for k, v in best_state.items()}
    return Recogniser(state, {"history": history, "best_validation_loss": best,
                              "train_domains": sorted(set(train_samples.domain.tolist())),
                              "train_samples": int(len(train_samples)), "seed": settings.seed})


def accuracy_report(probabilities: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    """Class, gesture and direction accuracy (thesis Table 3.1's last columns)."""
    predicted = np.asarray(probabilities).argmax(axis=1)
    labels = np.asarray(labels)
    return {"accuracy": float((predicted == labels).mean()),
            "gesture": float((gesture_of(predicted) == gesture_of(labels)).mean()),
            "direction": float((direction_of(predicted) == direction_of(labels)).mean())}
