"""Multi-robot fusion of referee signals as a chain problem (the opportunity of thesis 3.1
that the chapter does not take).

Several robots watch one referee; each gives class probabilities on sliding windows. The
decision is one label per window step, as a chain over states:

* ``idle`` (class 0: no signal);
* for each static signal ``c``, ``c@1 … c@d``: the signal held for 1, 2, … ``d`` steps
  (``d``: the minimum duration; ``c@d`` stays), entered only from ``idle`` and left only
  to it, from ``c@d``;
* the dynamic pair as its grammar says: the pushing motion ``push→c@1 … push→c@e`` (``e``:
  the push's own minimum, shorter), then its team pose ``c@1 … c@d`` (c = 12 or 13). Both
  pushes read the same evidence, ``p(12) + p(13)`` (the motion is the pair's); every held
  state reads its own class. A window of 12's pose alone looks like kick-in left, so the
  recogniser splits it between 1 and 12 and the pose steps hardly decide; the push does.
  (Pose groups, a held 12 or 1 reading ``p(1) + p(12)``, were tried: on development
  streams they let a push window count as kick-in too, and one robot's chain fell 4
  points below its own argmax.)

A state's unary cost is the fused evidence ``−Σ_r log(λ_r p_r(class) + (1 − λ_r) / C)``
(the push states read ``p(12) + p(13)``): each robot is trusted with probability ``λ_r``,
a reliability learned from its viewpoint (:class:`Reliability`), and is otherwise noise,
so one robot's confident mistake costs at most ``−log((1 − λ_r) / C)``; the transitions cost ``−log`` of the stream's switching
probabilities. The chain compiles to a :class:`~qvision.BinaryProgram` that every solver
takes and is decoded exactly by ``viterbi``; ``boltzmann`` after an exact solver gives the
per-step posteriors, which :func:`announce` turns into decisions with their latency.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from qvision.errors import ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.problem import Problem
from qvision.program import BinaryProgram
from qvision.program.chain import Chain
from qvision.validate import whole_number

from .signals import DYNAMIC_CLASSES, NUM_CLASSES, STATIC_CLASSES

__all__ = ["FusionSettings", "Reliability", "RefereeFusion", "Fused", "announce", "fused_log_evidence",
           "fit_fusion", "fit_temperature", "signal_segments", "signal_decisions", "signal_accuracy",
           "voted_accuracy", "vote_accuracy", "shipped_fusion"]


@dataclass(frozen=True)
class FusionSettings:
    """The stream model: minimum signal duration (steps), the chance per step that a signal
    starts (from idle) and that a held one ends, and the share of dynamic signals."""

    min_duration: int = 4
    push_duration: int = 2
    start: float = 0.12
    end: float = 0.08
    dynamic_share: float = 2 / 13
    evidence_scale: float = 1.0  # overlapping windows are not independent looks: fitted < 1

    def check(self) -> "FusionSettings":
        whole_number(self.min_duration, "min_duration", "use a whole number of steps >= 1", low=1)
        whole_number(self.push_duration, "push_duration", "use a whole number of steps >= 1", low=1)
        for name in ("start", "end", "dynamic_share"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 1):
                raise ValidationError(name, f"is {value!r}", "use a probability strictly between 0 and 1")
        if not (isinstance(self.evidence_scale, (int, float)) and 0 < self.evidence_scale < np.inf):
            raise ValidationError("evidence_scale", f"is {self.evidence_scale!r}", "use a positive number")
        return self

    @classmethod
    def fit(cls, step_labels: list[np.ndarray], min_duration: int = 4) -> "FusionSettings":
        """The switching probabilities counted on training streams' step labels."""
        starts = ends = idle_steps = held = 0
        dynamic = signals = 0
        for labels in step_labels:
            labels = np.asarray(labels)
            change = np.flatnonzero(np.diff(labels) != 0) + 1
            pieces = np.split(labels, change)
            for piece in pieces:
                if piece[0] == 0:
                    idle_steps += len(piece)
                else:
                    signals += 1
                    dynamic += int(piece[0] in DYNAMIC_CLASSES)
                    held += max(len(piece) - min_duration, 0) + 1
                    ends += 1
            starts += sum(1 for p in pieces[1:] if p[0] != 0)
        return cls(min_duration, start=min(max(starts / max(idle_steps, 1), 1e-3), 0.9),
                   end=min(max(ends / max(held, 1), 1e-3), 0.9),
                   dynamic_share=min(max(dynamic / max(signals, 1), 1e-3), 0.9)).check()


def fused_log_evidence(probabilities: np.ndarray, reliability: np.ndarray, classes=None) -> np.ndarray:
    """``Σ_r log(λ_r p_r(c) + (1 − λ_r) / C)`` for probabilities ``(R, T, C)``: ``(T, C)``,
    or ``(T,)`` for the group ``classes`` read as one (``p_r`` their sum, ``k / C`` the
    floor of ``k`` classes)."""
    p = np.asarray(probabilities)
    lam = np.asarray(reliability, dtype=float)[:, None, None]
    share, k = (p, 1) if classes is None else (p[:, :, list(classes)].sum(axis=2, keepdims=True), len(classes))
    out = np.log(lam * share + (1 - lam) * k / NUM_CLASSES).sum(axis=0)
    return out if classes is None else out[:, 0]


@dataclass(frozen=True)
class Reliability:
    """How far a robot's recogniser is trusted, from its viewpoint:
    ``λ = sigmoid(θ · (1, distance, angle, lost))`` (distance in metres, angle over 90°,
    the share of its keypoints lost)."""

    theta: tuple[float, float, float, float] = (3.0, 0.0, 0.0, 0.0)

    def weights(self, viewpoints: np.ndarray) -> np.ndarray:
        """``λ_r`` of each robot, in (0, 1)."""
        v = np.asarray(viewpoints, dtype=float).reshape(-1, 3)
        z = self.theta[0] + v @ np.asarray(self.theta[1:])
        return 1.0 / (1.0 + np.exp(-z))


@dataclass(frozen=True)
class Fused:
    """A decoded stream: one class per window step."""

    labels: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"labels": self.labels.tolist()}


class RefereeFusion(Problem):
    """One referee stream seen by several robots, to be labelled step by step.

    Parameters
    ----------
    probabilities : (R, T, C) array
        Each robot's class probabilities per window step (rows sum to 1).
    weights : (R,) array, optional
        Each robot's reliability ``λ_r`` in [0, 1] (default: 0.9 each; see :class:`Reliability`).
    settings : FusionSettings, optional
    """

    kind = "referee-fusion"

    def __init__(self, probabilities, weights=None, settings: FusionSettings | None = None):
        p = np.asarray(probabilities, dtype=float)
        if p.ndim != 3 or p.shape[2] != NUM_CLASSES or p.shape[0] < 1 or p.shape[1] < 1:
            raise ValidationError("probabilities", f"have shape {p.shape}, expected (robots, steps, {NUM_CLASSES})",
                                  "give each robot's class probabilities per window step")
        if not np.all(np.isfinite(p)) or (p < 0).any() or not np.allclose(p.sum(axis=2), 1.0, atol=1e-3):
            raise ValidationError("probabilities", "hold NaN, negative values or rows that do not sum to 1",
                                  "give probability vectors (a softmax output)")
        w = np.full(p.shape[0], 0.9) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
        if w.shape != (p.shape[0],) or not np.all(np.isfinite(w)) or (w < 0).any() or (w > 1).any():
            raise ValidationError("weights", f"have shape {w.shape} for {p.shape[0]} robots, or a value "
                                  "outside [0, 1]", "give one reliability in [0, 1] per robot")
        self.probabilities, self.weights = p, w
        self.settings = (settings or FusionSettings()).check()
        self._chain: Chain | None = None

    def alone(self, robot: int) -> "RefereeFusion":
        """The same stream decided from one robot's evidence only (its reliability, the
        same stream model): what that robot would say by itself."""
        robot = whole_number(robot, "robot", f"use a robot index in 0..{len(self.weights) - 1}", low=0,
                     high=len(self.weights) - 1)
        return RefereeFusion(self.probabilities[robot:robot + 1], self.weights[robot:robot + 1], self.settings)

    # ------------------------------------------------------------------ states
    @property
    def num_steps(self) -> int:
        return self.probabilities.shape[1]

    def states(self) -> list[tuple[str, int, int]]:
        """``(kind, class, age)`` of every chain state: ``("idle", 0, 0)``, ``("hold", c, a)``,
        ``("push", c, a)`` (the motion before pose ``c``); the order of a step's candidates."""
        d = self.settings.min_duration
        out = [("idle", 0, 0)]
        out += [("hold", c, a) for c in STATIC_CLASSES + DYNAMIC_CLASSES for a in range(1, d + 1)]
        out += [("push", c, a) for c in DYNAMIC_CLASSES for a in range(1, self.settings.push_duration + 1)]
        return out

    def _transitions(self) -> np.ndarray:
        s, d = self.settings, self.settings.min_duration
        states = self.states()
        index = {state: k for k, state in enumerate(states)}
        cost = np.full((len(states),) * 2, np.inf)
        static_share = (1 - s.dynamic_share) / len(STATIC_CLASSES)
        cost[0, 0] = -np.log1p(-s.start)
        for c in STATIC_CLASSES:
            cost[0, index["hold", c, 1]] = -np.log(s.start * static_share)
        for c in STATIC_CLASSES + DYNAMIC_CLASSES:
            for a in range(1, d):
                cost[index["hold", c, a], index["hold", c, a + 1]] = 0.0
            cost[index["hold", c, d], index["hold", c, d]] = -np.log1p(-s.end)
            cost[index["hold", c, d], 0] = -np.log(s.end)
        e = s.push_duration
        for c in DYNAMIC_CLASSES:  # idle -> the push -> its pose
            cost[0, index["push", c, 1]] = -np.log(s.start * s.dynamic_share / len(DYNAMIC_CLASSES))
            for a in range(1, e):
                cost[index["push", c, a], index["push", c, a + 1]] = 0.0
            last = index["push", c, e]
            cost[last, last] = -np.log1p(-s.end)
            cost[last, index["hold", c, 1]] = -np.log(s.end)
        return cost

    def _unary(self) -> np.ndarray:
        """``(T, K)`` fused evidence costs of every state: a held or idle state reads its
        class, a push the dynamic pair's (:func:`fused_log_evidence`)."""
        single = fused_log_evidence(self.probabilities, self.weights)
        push = fused_log_evidence(self.probabilities, self.weights, DYNAMIC_CLASSES)
        columns = [push if kind == "push" else single[:, c] for kind, c, _ in self.states()]
        return -self.settings.evidence_scale * np.stack(columns, axis=1)

    def chain(self) -> Chain:
        """The decision chain over the program's variables (see the module docstring)."""
        if self._chain is None:
            unary, trans = self._unary(), self._transitions()
            k = unary.shape[1]
            self._chain = Chain(np.arange(self.num_steps + 1) * k, unary.ravel(),
                                np.tile(trans.ravel(), self.num_steps - 1))
        return self._chain

    def size_estimate(self) -> ProblemSize:
        k = len(self.states())
        allowed = int(np.isfinite(self._transitions()).sum())
        return ProblemSize(self.num_steps * k, allowed * (self.num_steps - 1) + self.num_steps * k * (k - 1) // 2,
                           int(k) ** self.num_steps, items=self.num_steps)

    # ------------------------------------------------------------------ program
    def variable_labels(self) -> list[tuple]:
        """``(step, kind, class, age)`` of every state at every step, in program order."""
        return [(t, kind, c, a) for t in range(self.num_steps) for kind, c, a in self.states()]

    def compile(self) -> BinaryProgram:
        return self.chain().program(self.variable_labels())

    def labels_of_states(self, choice) -> np.ndarray:
        """Per-step classes of a path of chain states ``(T,)`` (a push step is its pose's)."""
        classes = np.array([c for _, c, _ in self.states()])
        return classes[np.asarray(choice, dtype=np.int64)]

    def decode(self, sample) -> Fused:
        choice = self.chain().decode(sample)
        if (choice < 0).any():
            raise ValidationError("sample", "is not one state per step", "decode a feasible sample")
        return Fused(self.labels_of_states(choice))

    def class_marginals(self, temperature: float = 1.0) -> np.ndarray:
        """``(T, C)`` posterior of each step's class, by forward–backward on the chain."""
        marginals, _ = self.chain().marginals(temperature)
        classes = np.array([c for _, c, _ in self.states()])
        gamma = np.stack(marginals)  # (T, K)
        out = np.zeros((self.num_steps, NUM_CLASSES))
        np.add.at(out, (slice(None), classes), gamma)
        return out

    def log_likelihood(self, labels, ignore=None) -> float:
        """``log P(labels | evidence)`` of per-step classes under the chain: every state path
        that gives those classes, over all paths (the conditional likelihood a CRF fits);
        steps where ``ignore`` holds may take any class."""
        labels = np.asarray(labels, dtype=np.int64)
        if labels.shape != (self.num_steps,):
            raise ValidationError("labels", f"have shape {labels.shape}", f"give one class per step ({self.num_steps})")
        chain = self.chain()
        classes = np.array([c for _, c, _ in self.states()])
        keep = classes[None, :] == labels[:, None]
        if ignore is not None:
            keep |= np.asarray(ignore, dtype=bool)[:, None]
        clamped = np.where(keep, chain.unary.reshape(self.num_steps, -1), np.inf)
        if not np.isfinite(clamped).any(axis=1).all():
            return -np.inf
        allowed = Chain(chain.offsets, np.where(np.isfinite(clamped), clamped, 1e6).ravel(), chain.pair_cost)
        return allowed.log_partition() - chain.log_partition()

    def posterior_temperature(self, sigma: float) -> float:
        """``sigma`` (1: the chain's own posterior; its costs are already ``−log`` terms)."""
        return float(sigma)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        s = self.settings
        return {"probabilities": self.probabilities.tolist(), "weights": self.weights.tolist(),
                "settings": {"min_duration": s.min_duration, "push_duration": s.push_duration,
                             "start": s.start, "end": s.end, "dynamic_share": s.dynamic_share,
                             "evidence_scale": s.evidence_scale}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RefereeFusion":
        try:
            return cls(data["probabilities"], data.get("weights"), FusionSettings(**data.get("settings", {})))
        except TypeError as error:
            raise ValidationError("settings", f"are not fusion settings ({error})",
                                  "give min_duration, start, end and dynamic_share") from None


RIDGE = 0.01


def fit_fusion(streams: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Reliability:
    """The reliability θ under which the robots' pooled evidence tells each true signal of
    development streams ``(probabilities (R, T, C), viewpoints (R, 3), step labels (T,))``
    best from the other classes: per signal, ``softmax_c(s · Σ_r Σ_t log(λ_r p_rt(c) +
    (1 − λ_r) / C))`` at the true class, with a free scale ``s`` that absorbs how much
    the overlapping windows repeat themselves.

    Why not the chain's own conditional likelihood (:meth:`RefereeFusion.log_likelihood`)?
    On the development streams it drives every ``λ`` to about 0.2 and the signals right to
    0.77, against 0.87 at ``λ = 0.95``: it pays for calibration with decisions, and the
    posteriors are calibrated by :func:`fit_temperature` instead."""
    from scipy.optimize import minimize

    segments = []
    for p, view, labels in streams:
        log_p = np.asarray(p, dtype=float)
        for a, b, c in signal_segments(labels):
            segments.append((log_p[:, a:b], np.asarray(view, float), c))

    def loss(x):
        model = Reliability(tuple(x[:4]))
        total = 0.0
        for p, view, c in segments:
            score = np.exp(x[4]) * fused_log_evidence(p, model.weights(view)).sum(axis=0)
            score -= score.max()
            total -= score[c] - np.log(np.exp(score).sum())
        # A little ridge keeps λ a smooth function of the viewpoint (unpenalised, the fit
        # makes it a 0/1 step on the development streams' few views)
        return total / max(len(segments), 1) + RIDGE * float(np.sum(np.square(x[1:4])))

    start = np.array([*Reliability().theta, np.log(0.1)])
    simplex = start + np.vstack([np.zeros(5), np.diag([1.0, 0.3, 1.0, 2.0, 0.5])])
    best = minimize(loss, start, method="Nelder-Mead",
                    options={"maxiter": 600, "xatol": 1e-3, "fatol": 1e-6, "initial_simplex": simplex})
    return Reliability(tuple(float(t) for t in best.x[:4]))


def fit_temperature(streams: list[tuple[np.ndarray, np.ndarray, np.ndarray]], reliability: Reliability,
                    settings: FusionSettings) -> float:
    """The temperature at which the chain's per-step class posteriors
    (:meth:`RefereeFusion.class_marginals`) give the true classes the highest likelihood
    on development streams: what makes them calibrated."""
    from scipy.optimize import minimize_scalar

    problems = [(RefereeFusion(p, reliability.weights(view), settings), np.asarray(labels))
                for p, view, labels in streams]

    def loss(log_t):
        total = 0.0
        for problem, labels in problems:
            m = problem.class_marginals(float(np.exp(log_t)))
            total -= np.log(np.maximum(m[np.arange(len(labels)), labels], 1e-12)).sum()
        return total

    return float(np.exp(minimize_scalar(loss, bounds=(np.log(0.2), np.log(50.0)), method="bounded",
                                        options={"xatol": 1e-3}).x))


def signal_segments(step_labels) -> list[tuple[int, int, int]]:
    """``(first step, end step, class)`` of every signal (a run of one non-zero class)."""
    y = np.asarray(step_labels)
    bounds = np.r_[0, np.flatnonzero(np.diff(y) != 0) + 1, len(y)]
    return [(int(a), int(b), int(y[a])) for a, b in zip(bounds[:-1], bounds[1:]) if y[a] != 0]


def signal_decisions(labels, truth, late: int = 2) -> np.ndarray:
    """Per true signal, the class a step labelling says for it: the most frequent non-zero
    label over its steps and the ``late`` after (0 where it says none)."""
    labels = np.asarray(labels)
    out = []
    for a, b, _ in signal_segments(truth):
        part = labels[a:min(b + late, len(labels))]
        part = part[part != 0]
        out.append(int(np.bincount(part, minlength=NUM_CLASSES).argmax()) if len(part) else 0)
    return np.array(out, dtype=np.int64)


def signal_accuracy(labels, truth) -> float:
    """The share of true signals a step labelling gets right (:func:`signal_decisions`)."""
    classes = np.array([c for _, _, c in signal_segments(truth)])
    return float((signal_decisions(labels, truth) == classes).mean()) if len(classes) else float("nan")


def voted_accuracy(probabilities, truth) -> float:
    """Each robot decides every signal alone from its own argmax per window, and the
    robots vote (:func:`vote_accuracy`)."""
    return vote_accuracy([np.asarray(p).argmax(axis=1) for p in probabilities], truth)


def vote_accuracy(labellings, truth) -> float:
    """Each robot's step labelling decides every signal (:func:`signal_decisions`) and the
    robots vote (ties: the lower class): the share of signals the vote gets right."""
    decisions = np.stack([signal_decisions(labels, truth) for labels in labellings])
    classes = np.array([c for _, _, c in signal_segments(truth)])
    if not len(classes):
        return float("nan")
    votes = np.array([np.bincount(column, minlength=NUM_CLASSES).argmax() for column in decisions.T])
    return float((votes == classes).mean())


def shipped_fusion() -> tuple[Reliability, FusionSettings, float]:
    """The reliability, stream model and posterior temperature fitted on development
    streams (``data/fusion.json``, written by ``benchmarks/train_referee.py``)."""
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).with_name("data") / "fusion.json").read_text(encoding="utf-8"))
    return Reliability(tuple(data["theta"])), FusionSettings(**data["settings"]).check(), float(data["temperature"])


def announce(marginals: np.ndarray, threshold: float = 0.9) -> list[tuple[int, int]]:
    """``(step, class)`` of every decision: a signal is announced at the first step its
    posterior passes ``threshold``, once per run of steps where it stays above."""
    marginals = np.asarray(marginals)
    out, current = [], 0
    for t, row in enumerate(marginals):
        c = int(row.argmax())
        if c != 0 and row[c] >= threshold and c != current:
            out.append((t, c))
            current = c
        elif row[current] < threshold:
            current = 0
    return out
