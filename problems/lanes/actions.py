"""Actions read off a decoded lane path (thesis 2.3.3, "Action extraction").

- **Turns** from the segment annotation: every step on a segment marked left or right.
- **Lane changes** where the path moves to a neighbouring lane: directly to the
  neighbour, or — the corner case the thesis names — straight to a neighbour's successor
  (or a successor's neighbour), when the change happens where segments end. The change is
  labelled over the whole maneuver, not only at the switch: the lateral position across
  the switch (smoothed, Savitzky–Golay) is fitted by a cosine ramp from the old lane to the
  new one, and its start and end bound the label.
- Everything else is **cruise**. A transition between unconnected segments (weight
  ``alpha``) makes the path invalid: it has no action reading (a U-turn, a map error).

Ordered action sequences drop the timing: ``(c, c, ll, ll, c) → (c, ll, c)``. The N most
likely ordered sequences come from the N best paths (list Viterbi) weighted by their exact
posterior probability (forward algorithm), so each probability is a lower bound; or, as the
thesis ranks a network's per-step predictions, by the two-block model of eq. 2.5–2.7 over
per-step action probabilities (:func:`block_sequences`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .generator import ACTIONS, CHANGE_LEFT, CHANGE_RIGHT, CRUISE, TURN_LEFT, TURN_RIGHT
from .model import LaneAssignment

__all__ = ["Annotation", "extract_actions", "ordered_sequence", "likely_sequences", "action_probabilities",
           "path_posterior", "block_sequences",
           "ABBREVIATIONS"]

ABBREVIATIONS = {"cruise": "c", "turn_left": "tl", "turn_right": "tr", "lane_change_left": "ll",
                 "lane_change_right": "lr"}
SEARCH = 60  # steps either side of a switch where the maneuver's ends are looked for
COARSE = 3   # the ramp search's first stride, in steps


@dataclass
class Annotation:
    """Per-step actions (indices into :data:`ACTIONS`) of one path, and whether the path is
    valid (only transitions along the graph)."""

    actions: np.ndarray
    valid: bool
    # log posterior probability of the path, where it is known (path_posterior): on a long
    # trajectory every single path's probability underflows to 0.0, its log does not.
    log_probability: float = float("nan")

    @property
    def names(self) -> list[str]:
        return [ACTIONS[a] for a in self.actions]

    def ordered(self) -> tuple[str, ...]:
        return ordered_sequence(self.actions)


def ordered_sequence(actions) -> tuple[str, ...]:
    """Abbreviated actions with repeats collapsed, e.g. ``("c", "ll", "c")``."""
    actions = np.asarray(actions)
    if not len(actions):
        return ()
    keep = np.r_[True, actions[1:] != actions[:-1]]
    return tuple(ABBREVIATIONS[ACTIONS[a]] for a in actions[keep])


def _side(problem: LaneAssignment, u: int, v: int) -> str | None:
    """``"left"``/``"right"`` if ``u → v`` is a lane change (directly or across a segment
    end), ``"same"`` for staying or following the lane, ``None`` if unconnected."""
    graph, ids = problem.lane_map.graph, problem.lane_map.ids
    a, b = ids[u], ids[v]
    if a == b:
        return "same"
    relation = graph.edges[a, b]["relation"] if graph.has_edge(a, b) else None
    if relation in ("left", "right"):
        return relation
    if relation in ("successor", "predecessor"):
        return "same"
    for w, r in graph[a].items():  # a neighbour's successor, or a successor's neighbour
        if r["relation"] in ("left", "right") and graph.has_edge(w, b) and graph.edges[w, b]["relation"] == "successor":
            return r["relation"]
        if r["relation"] == "successor" and graph.has_edge(w, b) and graph.edges[w, b]["relation"] in ("left", "right"):
            return graph.edges[w, b]["relation"]
    return None


def _ramp_fit(lateral: np.ndarray, starts: np.ndarray, ends: np.ndarray, shift: float
              ) -> tuple[int, int, float]:
    """The cosine ramp of height ``shift`` that best fits ``lateral`` (its baseline fitted
    too), by least squares over every ``start < end`` among ``starts``, ``ends`` (indices
    into ``lateral``; they may lie outside it, for maneuvers cut by the trajectory's ends).
    Returns start, end and the residual sum of squares."""
    coarse = _ramp_grid(lateral, starts[::COARSE], ends[::COARSE], shift)  # then refine near it
    near_starts = starts[np.abs(starts - coarse[0]) <= COARSE]
    near_ends = ends[np.abs(ends - coarse[1]) <= COARSE]
    return _ramp_grid(lateral, near_starts, near_ends, shift)


RAMP_TABLE_CACHED = 512  # ramp lengths whose table is kept between calls (2 MiB)


def _build_ramp_table(size: int) -> np.ndarray:
    """Row ``L`` (up to ``size``): the cosine ramp of length ``L`` read at ``k = t − s0``,
    column ``k + 1`` (column 0, before the ramp: 0; from column ``L + 1``, after it: 1).
    Exactly the values ``0.5 − 0.5 cos(π clip((k + 0.5) / L, 0, 1))`` the fit would compute
    cell by cell."""
    lengths = np.arange(size + 1)[:, None]
    k = np.arange(size)[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ramp = 0.5 - 0.5 * np.cos(np.pi * ((k + 0.5) / lengths))
    return np.hstack([np.zeros((size + 1, 1)), np.where(k < lengths, ramp, 1.0), np.ones((size + 1, 1))])


@functools.lru_cache(maxsize=1)
def _cached_ramp_table() -> np.ndarray:
    return _build_ramp_table(RAMP_TABLE_CACHED)


def _ramp_table(longest: int) -> np.ndarray:
    """A table with rows for every ramp length up to ``longest`` (the cached one when it
    is long enough; its extra columns read 1, after every ramp)."""
    return _cached_ramp_table() if longest <= RAMP_TABLE_CACHED else _build_ramp_table(longest)


def _ramp_grid(lateral, starts, ends, shift):
    t = np.arange(len(lateral))
    s0, s1 = np.repeat(starts, len(ends)), np.tile(ends, len(starts))
    keep = s1 > s0
    s0, s1 = s0[keep], s1[keep]
    length = s1 - s0 + 1
    table = _ramp_table(int(length.max()))
    width = table.shape[1]
    column = np.minimum(np.maximum(t[None] - s0[:, None], -1), length[:, None]) + 1  # clip, cheaper
    ramp = table.ravel().take(length[:, None] * width + column)
    residual = lateral[None] - shift * ramp
    residual -= residual.mean(axis=1, keepdims=True)
    sse = (residual ** 2).sum(axis=1)
    best = int(np.argmin(sse))
    return int(s0[best]), int(s1[best]), float(sse[best])


def _savgol_operators(window: int = 9, order: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Savitzky–Golay smoothing as fixed linear maps: the centre weights, and the map from
    the first ``window`` samples to the first ``window // 2`` outputs (a polynomial fitted to
    them and evaluated there: scipy's ``mode="interp"``); the last ones mirror it."""
    half = window // 2
    vander = np.vander(np.arange(window, dtype=float), order + 1, increasing=True)
    fit = np.linalg.pinv(vander)  # samples -> polynomial coefficients
    return vander[half] @ fit, vander[:half] @ fit


SAVGOL_CENTRE, SAVGOL_EDGE = _savgol_operators()


def _smoothed(values: np.ndarray) -> np.ndarray:
    """``scipy.signal.savgol_filter(values, 9, 2)`` (tested against it), without its
    per-call fitting of the edges (annotating calls it a few times per trajectory)."""
    values = np.asarray(values, dtype=float)
    n, window = len(values), len(SAVGOL_CENTRE)
    if n < window:
        return values
    half = window // 2
    out = np.empty(n)
    out[half:n - half] = np.correlate(values, SAVGOL_CENTRE, mode="valid")
    out[:half] = SAVGOL_EDGE @ values[:window]
    out[n - half:] = (SAVGOL_EDGE @ values[::-1][:window])[::-1]
    return out


def _label(actions: np.ndarray, span: np.ndarray, side: str) -> None:
    span = span[actions[span] == CRUISE]   # a turn keeps its label
    actions[span] = CHANGE_LEFT if side == "left" else CHANGE_RIGHT


def _partial_change(problem: LaneAssignment, lateral, states, lo: int, hi: int, at_end: bool):
    """A lane change cut by the trajectory's end (``at_end``) or start, whose switch of
    lane lies outside the trajectory: ``(first, last, side)`` of its steps, or ``None``.
    Accepted when the ramp explains most of the lateral variation and moves half a metre."""
    graph, ids, index = problem.lane_map.graph, problem.lane_map.ids, problem.lane_map.index
    edge = hi - 1 if at_end else lo
    state = states[edge]
    position = _smoothed(lateral[lo:hi])
    n = len(position)
    if np.ptp(position) < 0.5:   # no half-metre of lateral motion: no maneuver
        return None
    flat = float(((position - position.mean()) ** 2).sum())
    sides = {index[n]: r["relation"] for n, r in graph[ids[state]].items() if r["relation"] in ("left", "right")}
    if not sides:
        return None
    segments = [state, *sides]
    offsets = dict(zip(segments, problem.lateral_offsets([edge], segments)[0].tolist()))
    best = None
    for neighbour, side in sides.items():
        gap = float(offsets[state] - offsets[neighbour])  # the neighbour's centre in this lane's frame
        if at_end:   # drifting from this lane towards the neighbour
            start, end, sse = _ramp_fit(position, np.arange(0, n), np.arange(n, n + SEARCH), -gap)
            moved = _ramp_height(n - 1, start, end) * gap
            found = (lo + start, hi - 1, side)
        else:        # arriving in this lane from the neighbour
            start, end, sse = _ramp_fit(position, np.arange(-SEARCH, 0), np.arange(1, n), -gap)
            moved = (1 - _ramp_height(0, start, end)) * gap
            found = (lo, lo + end, "right" if side == "left" else "left")
        if sse < 0.3 * flat and abs(moved) > 0.5 and (best is None or sse < best[0]):
            best = (sse, found)
    return best[1] if best else None


def _ramp_height(t: int, start: int, end: int) -> float:
    u = np.clip((t - start + 0.5) / (end - start + 1), 0, 1)
    return float(0.5 - 0.5 * np.cos(np.pi * u))


def extract_actions(problem: LaneAssignment, choice) -> Annotation:
    """Actions of the path ``choice`` (local candidate indices per step)."""
    choice = np.asarray(choice, dtype=np.int64)
    T = problem.num_steps
    var = problem.offsets[:-1] + choice
    states = problem.segment[var]
    lateral = problem.lateral[var]
    turn = problem.lane_map.turn[states]
    actions = np.full(T, CRUISE, dtype=np.int64)
    actions[turn == "left"] = TURN_LEFT
    actions[turn == "right"] = TURN_RIGHT
    valid = True
    switches = np.flatnonzero(states[1:] != states[:-1]) + 1
    changes = []
    for k in switches:
        side = _side(problem, states[k - 1], states[k])
        if side is None:
            valid = False
        elif side in ("left", "right"):
            changes.append((int(k), side))
    for n, (k, side) in enumerate(changes):
        lo = max(0, k - SEARCH, changes[n - 1][0] if n else 0)
        hi = min(T, k + SEARCH, changes[n + 1][0] if n + 1 < len(changes) else T)
        # the lateral position in the old lane's frame: offsets from the old lane's
        # segments before the switch, from the new lane's plus their distance after it
        near = problem.lateral_offsets([k - 1, k], states[k - 1:k + 1])
        shift = float(np.mean(near[:, 0] - near[:, 1]))
        position = _smoothed(np.where(np.arange(lo, hi) < k, lateral[lo:hi], lateral[lo:hi] + shift))
        starts = np.arange(-SEARCH if lo == 0 else 0, k - lo + 1)
        ends = np.arange(k - lo, hi - lo + (SEARCH if hi == T else 0))
        start, end, _ = _ramp_fit(position, starts, ends, shift)
        _label(actions, np.arange(max(lo + start, 0), min(lo + end, T - 1) + 1), side)
    # maneuvers cut by the trajectory's ends before (or after) the lane switched
    first = changes[0][0] if changes else T
    last = changes[-1][0] if changes else 0
    for at_end, lo, hi in ((True, last, T), (False, 0, first)):
        if hi - lo >= 9:
            found = _partial_change(problem, lateral, states, lo, hi, at_end)
            if found:
                _label(actions, np.arange(found[0], found[1] + 1), found[2])
    return Annotation(actions, valid)


def path_posterior(problem: LaneAssignment, paths: int = 10) -> list[tuple[Annotation, float]]:
    """The ``paths`` best paths' annotations with their exact posterior probabilities
    (``exp(−cost − log Z)``, ``Z`` by the forward algorithm), best first."""
    from .decoding import best_paths, log_partition

    choice, cost = best_paths(problem, paths)
    log_p = -cost - log_partition(problem)
    out = []
    for c, lp in zip(choice, log_p):
        annotation = extract_actions(problem, c)
        annotation.log_probability = float(lp)
        out.append((annotation, float(np.exp(lp))))
    return out


def _relative_weights(posterior) -> np.ndarray:
    """The paths' probabilities normalised over them, from their logs where known (the
    probabilities themselves may all be 0.0 on a long trajectory)."""
    logs = np.array([a.log_probability for a, _ in posterior], dtype=float)
    if len(logs) and np.isfinite(logs).all():
        relative = np.exp(logs - logs.max())
        return relative / relative.sum()
    p = np.array([p for _, p in posterior], dtype=float)
    return p / p.sum() if p.sum() > 0 else np.full(len(p), 1.0 / max(len(p), 1))


def action_probabilities(problem: LaneAssignment, paths: int = 10, posterior=None) -> tuple[np.ndarray, float]:
    """``(T, 5)`` probability of every action per step over the ``paths`` best paths
    (normalised over them), and the posterior mass those paths hold."""
    posterior = path_posterior(problem, paths) if posterior is None else posterior
    mass = sum(p for _, p in posterior)
    out = np.zeros((problem.num_steps, len(ACTIONS)))
    for (annotation, _), weight in zip(posterior, _relative_weights(posterior)):
        out[np.arange(problem.num_steps), annotation.actions] += weight
    return out, float(mass)


def likely_sequences(problem: LaneAssignment, count: int = 3, paths: int = 10,
                     posterior=None) -> list[tuple[tuple[str, ...], float]]:
    """The ``count`` most likely ordered action sequences with their posterior
    probability summed over the ``paths`` best paths (so each is a lower bound)."""
    posterior = path_posterior(problem, paths) if posterior is None else posterior
    totals: dict[tuple[str, ...], float] = {}
    for annotation, p in posterior:
        key = annotation.ordered()
        totals[key] = totals.get(key, 0.0) + p
    return sorted(totals.items(), key=lambda item: -item[1])[:count]


def block_sequences(probabilities: np.ndarray, count: int = 3) -> list[tuple[tuple[str, ...], float]]:
    """The ``count`` most likely ordered sequences of at most two actions by the block
    model of thesis eq. 2.5–2.7, from per-step action probabilities ``(T, 5)``.

    A block of one action is as likely as its least likely step (eq. 2.6); a sequence
    ``(a1, a2)`` switching after step ``t_s`` scores the product of its two blocks (eq. 2.5),
    maximised over ``t_s`` (eq. 2.7). Sequences are ranked by that score, which is not
    normalised (the thesis ranks, it does not sum).
    """
    p = np.asarray(probabilities, dtype=float)
    T, K = p.shape
    prefix = np.minimum.accumulate(p, axis=0)                       # min over steps 0..t
    suffix = np.minimum.accumulate(p[::-1], axis=0)[::-1]           # min over steps t..T-1
    scores = {(ACTIONS[a],): float(prefix[-1, a]) for a in range(K)}
    if T > 1:
        # (a1, a2) switching after t: prefix[t, a1] * suffix[t + 1, a2], for t in 0..T-2
        pair = prefix[:-1, :, None] * suffix[1:, None, :]           # (T-1, K, K)
        best = pair.max(axis=0)
        for a1 in range(K):
            for a2 in range(K):
                if a1 != a2:
                    scores[(ACTIONS[a1], ACTIONS[a2])] = float(best[a1, a2])
    ranked = sorted(scores.items(), key=lambda item: -item[1])[:count]
    return [(tuple(ABBREVIATIONS[a] for a in key), score) for key, score in ranked]
