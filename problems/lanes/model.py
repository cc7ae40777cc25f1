"""``lane-assignment``: the lane-graph HMM of thesis 2.3.3 as a problem family.

The hidden state at step ``t`` is the lane segment the vehicle is on, among the segments
within ``gate`` metres of its position (5 m in the thesis). Costs are negative logs:

- unary ``u_t(s) = d²/(2σ²) + log(σ√(2π))``, the Gaussian emission of the distance ``d``
  of the sample to the segment's centre line;
- pairwise ``w(s, s') = −log A[s, s']`` between consecutive steps, with ``A`` from the
  graph: staying 1.0, successor 1.0, predecessor 0.5, neighbour 0.3, and ``alpha``
  (0.001) between unconnected segments. A change straight into a neighbour's successor
  (or a successor's neighbour) counts as a neighbour transition: the vehicle changed lanes
  just where the segments end. Rows of ``A`` are not normalised (thesis): a segment with
  many continuations does not make paths through it dearer.

The objective of a path is ``−log`` of the HMM's joint density of states and samples, so
the Boltzmann distribution at temperature 1 is the HMM posterior over paths. Compiled, it
is a one-hot row per step and chain couplings between consecutive steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from qvision.errors import ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.problem import Problem
from qvision.program import BinaryProgram
from qvision.program.chain import Chain, consecutive_pairs
from qvision.validate import whole_number

from .defaults import MAX_STEPS
from .lanemap import MAX_COORDINATE, LaneMap

__all__ = ["LaneAssignment", "LanePath", "DEFAULT_WEIGHTS", "transition_matrix"]

DEFAULT_WEIGHTS = {"stay": 1.0, "successor": 1.0, "predecessor": 0.5, "neighbour": 0.3}
DEFAULT_ALPHA = 0.001
DEFAULT_GATE = 5.0
DEFAULT_SIGMA = 1.0
# Paths whose costs differ by this many nats (a likelihood ratio of 1.16) should be told apart:
# annealers end their schedules cold enough for it. (measured: docs/guide/defaults.md)
ENERGY_RESOLUTION = 0.15


def transition_matrix(lane_map: LaneMap, weights: dict[str, float] = DEFAULT_WEIGHTS) -> sp.csr_matrix:
    """``A`` without ``alpha``: ``(S, S)`` sparse, the weight of every connected pair
    (zero: unconnected). A pair that is both (say a neighbour's successor that is also a
    predecessor) takes the larger weight."""
    index, entries = lane_map.index, {}

    def put(u, v, weight):
        key = (index[u], index[v])
        entries[key] = max(entries.get(key, 0.0), weight)

    graph = lane_map.graph
    for u, v, relation in graph.edges(data="relation"):
        put(u, v, weights["neighbour"] if relation in ("left", "right") else weights[relation])
    for u in graph.nodes:  # lane changes across a segment boundary
        for v, relation in graph[u].items():
            if relation["relation"] in ("left", "right"):
                for w, r2 in graph[v].items():
                    if r2["relation"] == "successor" and w != u:
                        put(u, w, weights["neighbour"])
            if relation["relation"] == "successor":
                for w, r2 in graph[v].items():
                    if r2["relation"] in ("left", "right") and w != u:
                        put(u, w, weights["neighbour"])
    for k in range(lane_map.num_segments):
        put(lane_map.ids[k], lane_map.ids[k], weights["stay"])
    keys = np.array(list(entries), dtype=np.int64).reshape(-1, 2)
    return sp.csr_matrix((list(entries.values()), (keys[:, 0], keys[:, 1])),
                         shape=(lane_map.num_segments,) * 2)


def cached_transitions(lane_map: LaneMap, weights: dict[str, float]) -> sp.csr_matrix:
    """:func:`transition_matrix`, built once per map and weights (trajectories share it)."""
    cache = lane_map.__dict__.setdefault("_transitions", {})
    key = tuple(sorted(weights.items()))
    if key not in cache:
        cache[key] = transition_matrix(lane_map, weights)
    return cache[key]


def transition_weights(lane_map: LaneMap, weights: dict[str, float], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A[u, v]`` of :func:`cached_transitions` for index arrays ``u, v`` (zero where
    unconnected), by a lookup in its sorted row-major keys: scipy's fancy indexing cost
    more than the rest of a short trajectory's setup."""
    cache = lane_map.__dict__.setdefault("_transition_keys", {})
    name = tuple(sorted(weights.items()))
    if name not in cache:
        matrix = cached_transitions(lane_map, weights).sorted_indices()
        rows = np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr))
        cache[name] = (rows * matrix.shape[1] + matrix.indices, matrix.data)
    key, data = cache[name]
    if not len(key):
        return np.zeros(len(u))
    want = np.asarray(u, dtype=np.int64) * lane_map.num_segments + np.asarray(v, dtype=np.int64)
    where = np.minimum(np.searchsorted(key, want), len(key) - 1)
    return np.where(key[where] == want, data[where], 0.0)


@dataclass
class LanePath:
    """A decoded path: per step the segment's index in the map and its id (``""`` where a
    sample was not one-hot at that step)."""

    states: np.ndarray
    segments: list

    def to_dict(self) -> dict[str, Any]:
        return {"segments": self.segments}


class LaneAssignment(Problem):
    """Assign every sample of a trajectory to a lane segment (see the module docstring).

    Parameters
    ----------
    lane_map : LaneMap
    positions : (T, 2) array
        Samples in metres, in time order.
    sigma : float
        Standard deviation of the emission, metres.
    gate : float
        Only segments this close to a sample are its candidates. A sample with none is an
        error (it is off the map): cut the trajectory there, or raise the gate.
    alpha : float
        Weight of a transition between unconnected segments, in (0, 1].
    weights : dict, optional
        ``stay``, ``successor``, ``predecessor``, ``neighbour`` weights (the thesis' 1.0,
        1.0, 0.5, 0.3 by default).
    """

    kind = "lane-assignment"

    def __init__(self, lane_map: LaneMap, positions, *, sigma: float = DEFAULT_SIGMA,
                 gate: float = DEFAULT_GATE, alpha: float = DEFAULT_ALPHA, weights=None):
        if not isinstance(lane_map, LaneMap):
            raise ValidationError("lane_map", f"is a {type(lane_map).__name__}", "give a LaneMap")
        try:
            positions = np.asarray(positions, dtype=float)
        except (TypeError, ValueError):
            raise ValidationError("positions", "holds something other than numbers, or rows of "
                                  "different lengths", "give a (T, 2) array of x, y in metres") from None
        if positions.ndim != 2 or positions.shape[1] != 2 or len(positions) == 0:
            raise ValidationError("positions", f"has shape {positions.shape}",
                                  "give a non-empty (T, 2) array of x, y in metres")
        bad = np.flatnonzero(~np.isfinite(positions).all(axis=1))
        if len(bad):
            raise ValidationError("positions", f"sample {bad[0]} is NaN or infinite",
                                  "drop or interpolate the missing samples first")
        far = np.flatnonzero(np.abs(positions).max(axis=1) > MAX_COORDINATE)
        if far.size:
            raise ValidationError("positions", f"sample {far[0]} is {np.abs(positions[far[0]]).max():.3g} m "
                                  "from the map's origin", f"give metres in the map's frame (within "
                                  f"{MAX_COORDINATE:.0e} m of its origin)")
        for name, value in (("sigma", sigma), ("gate", gate)):
            if not (np.isfinite(value) and value > 0):
                raise ValidationError(name, f"is {value!r}", "use a positive number of metres")
        if not (np.isfinite(alpha) and 0 < alpha <= 1):
            raise ValidationError("alpha", f"is {alpha!r}", "use a weight in (0, 1], e.g. 0.001")
        self.weights = dict(DEFAULT_WEIGHTS, **(weights or {}))
        for name, value in self.weights.items():
            if name not in DEFAULT_WEIGHTS or not (np.isfinite(value) and value > 0):
                raise ValidationError("weights", f"{name}={value!r}",
                                      f"give positive weights for {', '.join(DEFAULT_WEIGHTS)}")
        self.lane_map, self.positions = lane_map, positions
        self.sigma, self.gate, self.alpha = float(sigma), float(gate), float(alpha)
        self.transitions = cached_transitions(lane_map, self.weights)

        distance, lateral, _ = lane_map.project(positions, within=gate)
        near = distance <= gate
        empty = np.flatnonzero(~near.any(axis=1))
        if len(empty):
            t = empty[0]
            raise ValidationError("positions", f"sample {t} at ({positions[t, 0]:.6g}, {positions[t, 1]:.6g}) "
                                  f"has no lane segment within the {gate:g} m gate (it is off the map)",
                                  "cut the trajectory where it leaves the map, or raise gate")
        self.step, self.segment = np.nonzero(near)        # candidates, step-major
        self.counts = np.bincount(self.step, minlength=len(positions))
        self.offsets = np.concatenate([[0], np.cumsum(self.counts)])
        d = distance[self.step, self.segment]
        self.lateral = lateral[self.step, self.segment]  # signed offset from each candidate's centre line
        self.emission_constant = math.log(self.sigma * math.sqrt(2 * math.pi))
        self.unary = d ** 2 / (2 * self.sigma ** 2) + self.emission_constant
        self.pair_a, self.pair_b = consecutive_pairs(self.counts)
        weight = transition_weights(lane_map, self.weights, self.segment[self.pair_a], self.segment[self.pair_b])
        self.pair_cost = -np.log(np.where(weight > 0, weight, self.alpha))
        self._chain: Chain | None = None

    def chain(self) -> Chain:
        """The HMM as a :class:`qvision.program.chain.Chain` over the program's variables (what the
        ``viterbi`` solver and :mod:`.decoding` read)."""
        if self._chain is None:
            self._chain = Chain(self.offsets, self.unary, self.pair_cost)
        return self._chain

    # ------------------------------------------------------------------ sizes
    @property
    def num_steps(self) -> int:
        return len(self.positions)

    @property
    def num_variables(self) -> int:
        return len(self.step)

    def size_estimate(self) -> ProblemSize:
        rows = int((self.counts * (self.counts - 1) // 2).sum())
        return ProblemSize(self.num_variables, len(self.pair_a) + rows,
                           math.prod(self.counts.tolist()), items=self.num_steps)

    # ------------------------------------------------------------------ program
    def variable_labels(self) -> list[tuple[int, str]]:
        """``(step, segment id)`` of every candidate, in program order."""
        ids = self.lane_map.__dict__.setdefault("_id_array", np.array(self.lane_map.ids, dtype=object))
        return list(zip(self.step.tolist(), ids[self.segment].tolist()))

    def compile(self) -> BinaryProgram:
        return self.chain().program(self.variable_labels(), feasible_choice=self.chain().cheapest(),
                                    energy_resolution=ENERGY_RESOLUTION)

    def encode(self, choice) -> np.ndarray:
        """Samples from per-step candidate choices (local indices, ``(T,)`` or ``(m, T)``)."""
        return self.chain().encode(choice)

    def _candidates(self, steps, segments) -> tuple[np.ndarray, np.ndarray]:
        """The candidate index of each (step, segment) pair, and whether it is one."""
        key = self.step * self.lane_map.num_segments + self.segment  # sorted: step-major, then segment
        want = np.asarray(steps) * self.lane_map.num_segments + np.asarray(segments)
        where = np.minimum(np.searchsorted(key, want), len(key) - 1)
        return where, key[where] == want

    def encode_states(self, states) -> np.ndarray:
        """A sample from per-step segment indices of the map (each must be a candidate)."""
        states = np.asarray(states, dtype=np.int64)
        if states.shape != (self.num_steps,):
            raise ValidationError("states", f"has shape {states.shape}", f"give one segment per step ({self.num_steps})")
        where, found = self._candidates(np.arange(self.num_steps), states)
        if not found.all():
            raise ValidationError("states", "holds a segment that is no candidate of its step",
                                  "give segments within the gate of each sample")
        return self.encode(where - self.offsets[:-1])

    def lateral_offsets(self, steps, segments) -> np.ndarray:
        """Signed lateral offsets ``(len(steps), len(segments))`` of the samples ``steps``
        from the map's ``segments`` (positive: left of the driving direction): read off the
        candidates where each pair is one (the same numbers), projected where not."""
        steps, segments = np.atleast_1d(steps), np.atleast_1d(segments)
        where, found = self._candidates(steps[:, None], segments[None, :])
        if found.all():
            return self.lateral[where]
        return self.lane_map.project(self.positions[steps], segments=segments)[1][:, segments]

    def choices(self, samples) -> np.ndarray:
        """Per sample and step the chosen candidate's local index (``-1`` unless one-hot)."""
        return self.chain().decode(np.atleast_2d(np.asarray(samples)))

    def decode(self, sample) -> LanePath:
        choice = self.choices(sample)[0]
        states = np.where(choice >= 0, self.segment[self.offsets[:-1] + np.maximum(choice, 0)], -1)
        return LanePath(states, [self.lane_map.ids[s] if s >= 0 else "" for s in states])

    # ------------------------------------------------------------------ posterior hooks
    def item_answer(self, sample) -> np.ndarray:
        return self.decode(sample).states

    def agreement_marginals(self, samples, probabilities) -> np.ndarray:
        """Per step, the posterior probability of the MAP path's segment."""
        choice = self.choices(samples)
        return np.asarray(probabilities) @ (choice == choice[0])

    def posterior_temperature(self, sigma: float) -> float:
        """``sigma`` (1 gives the HMM posterior: the objective is already ``−log p``)."""
        return float(sigma)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        return {"map": self.lane_map.to_dict(), "positions": self.positions.tolist(), "sigma": self.sigma,
                "gate": self.gate, "alpha": self.alpha, "weights": self.weights}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "LaneAssignment":
        return cls(LaneMap.from_dict(data["map"]), data["positions"], sigma=data["sigma"], gate=data["gate"],
                   alpha=data["alpha"], weights=data.get("weights"))

    @classmethod
    def generate(cls, *, seed: int | None = None, steps: int = 20, **params: Any) -> "LaneAssignment":
        """A generated trajectory of ``steps`` samples on the default synthetic map."""
        from .generator import drive, urban_map

        whole_number(steps, "steps", f"generate 2 to {MAX_STEPS:,} samples (almost three hours at 10 Hz)",
                     low=2, high=MAX_STEPS)
        world = urban_map()
        trajectory = drive(world, np.random.default_rng(seed), steps=steps)
        return cls(world.lane_map, trajectory.positions, **params)

    def __repr__(self) -> str:
        return (f"LaneAssignment({self.num_steps} steps, {self.num_variables} candidates, "
                f"map of {self.lane_map.num_segments} segments)")
