"""Lane maps as ``networkx`` graphs (thesis 2.3.2): lane segments and how they connect.

A node is a lane segment: a centre polyline in metres, driven from its first point to its
last, and a turn annotation (``"straight"``, ``"left"``, ``"right"``). A directed edge
``u → v`` carries ``relation``: ``"successor"`` (v continues u), ``"predecessor"`` (the
reverse of a successor edge, added with it), ``"left"`` or ``"right"`` (v is u's
neighbouring lane on that side, same direction).

File format (JSON), what :func:`read_map` reads and :func:`write_map` writes::

    {"segments": [{"id": "a", "polyline": [[x, y], ...], "turn": "straight"}, ...],
     "successors": [["a", "b"], ...],
     "neighbours": [["a", "c", "left"], ...]}   # c is left of a; a is right of c
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import networkx as nx
import numpy as np

from qvision.errors import ValidationError
from qvision.files import read_json, write_text_atomic

__all__ = ["LaneMap", "read_map", "write_map", "TURNS", "RELATIONS"]

TURNS = ("straight", "left", "right")
RELATIONS = ("successor", "predecessor", "left", "right")
_OPPOSITE = {"left": "right", "right": "left"}

# Coordinates beyond this are no local map in metres (and overflow the emission costs).
MAX_COORDINATE = 1e6


class LaneMap:
    """A validated lane graph with vectorised geometry queries.

    Parameters
    ----------
    segments : dict
        ``id -> (polyline (k, 2), turn)``.
    successors : iterable of (u, v)
    neighbours : iterable of (u, v, side)
        ``v`` is the neighbour of ``u`` on ``side``; the opposite edge is added too.
    """

    def __init__(self, segments, successors=(), neighbours=()):
        graph = nx.DiGraph()
        for sid, (polyline, turn) in segments.items():
            try:
                line = np.asarray(polyline, dtype=float)
            except (TypeError, ValueError):
                raise ValidationError(f"segment {sid!r}", "has a polyline of something other than numbers",
                                      "give a list of [x, y] points") from None
            if line.ndim != 2 or line.shape[1] != 2 or len(line) < 2:
                raise ValidationError(f"segment {sid!r}", f"has a polyline of shape {line.shape}",
                                      "give at least two (x, y) points")
            if not np.all(np.isfinite(line)):
                raise ValidationError(f"segment {sid!r}", "has NaN or infinite points", "give finite coordinates")
            if np.abs(line).max() > MAX_COORDINATE:
                raise ValidationError(f"segment {sid!r}", f"has a point {np.abs(line).max():.3g} m from the origin",
                                      f"lane maps are metres in a local frame, within {MAX_COORDINATE:.0e} m "
                                      "of its origin (subtract a reference point)")
            if np.linalg.norm(np.diff(line, axis=0), axis=1).sum() <= 1e-9:
                raise ValidationError(f"segment {sid!r}", "has zero length",
                                      "drop it or give its polyline two distinct points")
            if turn not in TURNS:
                raise ValidationError(f"segment {sid!r}", f"has turn {turn!r}", f"use one of {', '.join(TURNS)}")
            graph.add_node(sid, polyline=line, turn=turn)
        for u, v in successors:
            self._check_ends(graph, u, v, "successor")
            graph.add_edge(u, v, relation="successor")
            if not graph.has_edge(v, u):
                graph.add_edge(v, u, relation="predecessor")
        for u, v, side in neighbours:
            self._check_ends(graph, u, v, "neighbour")
            if side not in _OPPOSITE:
                raise ValidationError("neighbours", f"({u!r}, {v!r}) has side {side!r}", "use 'left' or 'right'")
            graph.add_edge(u, v, relation=side)
            graph.add_edge(v, u, relation=_OPPOSITE[side])
        if not graph.number_of_nodes():
            raise ValidationError("segments", "is empty", "give at least one lane segment")
        self.graph = graph
        self.ids = list(graph.nodes)
        self.index = {sid: k for k, sid in enumerate(self.ids)}
        self._pieces()

    @staticmethod
    def _check_ends(graph, u, v, kind: str) -> None:
        for end in (u, v):
            if end not in graph:
                raise ValidationError(f"{kind} edge ({u!r}, {v!r})", f"names {end!r}, which is no segment",
                                      "add the segment or drop the dangling edge")
        if u == v:
            raise ValidationError(f"{kind} edge ({u!r}, {v!r})", "joins a segment to itself", "drop it")

    def _pieces(self) -> None:
        """Every polyline piece, stacked, for distances to all segments at once."""
        starts, ends, owner, offset = [], [], [], []
        for k, sid in enumerate(self.ids):
            line = self.graph.nodes[sid]["polyline"]
            lengths = np.linalg.norm(np.diff(line, axis=0), axis=1)
            starts.append(line[:-1])
            ends.append(line[1:])
            owner.append(np.full(len(line) - 1, k))
            offset.append(np.concatenate([[0.0], np.cumsum(lengths)[:-1]]))
        self.piece_start, self.piece_end = np.vstack(starts), np.vstack(ends)
        self.piece_owner, self.piece_offset = np.concatenate(owner), np.concatenate(offset)
        self.piece_length = np.linalg.norm(self.piece_end - self.piece_start, axis=1)
        self.piece_low = np.minimum(self.piece_start, self.piece_end)
        self.piece_high = np.maximum(self.piece_start, self.piece_end)
        self.segment_length = np.bincount(self.piece_owner, self.piece_length, minlength=len(self.ids))
        self.turn = np.array([self.graph.nodes[s]["turn"] for s in self.ids])

    @property
    def num_segments(self) -> int:
        return len(self.ids)

    def project(self, points: np.ndarray, within: float | None = None, segments=None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance ``(m, S)`` of every point to every segment, the signed lateral offset
        (positive: left of the driving direction) and the arc length along the segment of
        the nearest point. With ``within``, only pieces whose bounding box comes that close
        to the points' bounding box are measured; with ``segments`` (indices), only those
        segments; other segments read ``inf``."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        pieces = np.arange(len(self.piece_owner))
        if segments is not None:
            pieces = np.flatnonzero(np.isin(self.piece_owner, segments))
        if within is not None and len(points):
            lo, hi = points.min(0) - within, points.max(0) + within
            pieces = pieces[np.all(self.piece_high[pieces] >= lo, axis=1) & np.all(self.piece_low[pieces] <= hi, axis=1)]
        m, S = len(points), self.num_segments
        distance, lateral, arc = np.full((m, S), np.inf), np.zeros((m, S)), np.zeros((m, S))
        if not len(pieces) or not m:
            return distance, lateral, arc
        start, direction = self.piece_start[pieces], self.piece_end[pieces] - self.piece_start[pieces]
        length2 = np.maximum((direction ** 2).sum(1), 1e-12)
        rel = points[:, None, :] - start[None]
        along = np.clip((rel * direction[None]).sum(-1) / length2, 0.0, 1.0)
        gap = rel - along[..., None] * direction[None]
        dist = np.sqrt((gap ** 2).sum(-1))
        owner = self.piece_owner[pieces]
        bounds = np.flatnonzero(np.r_[True, np.diff(owner) != 0])   # pieces are grouped by owner
        best = np.minimum.reduceat(dist, bounds, axis=1)
        # the first piece of each segment that reaches its minimum
        column = np.arange(len(pieces))
        group = np.repeat(np.arange(len(bounds)), np.diff(np.r_[bounds, len(pieces)]))
        first_hit = np.where(dist == best[:, group], column[None], len(pieces))
        pick = np.minimum.reduceat(first_hit, bounds, axis=1)
        rows = np.arange(m)[:, None]
        cross = direction[pick, 0] * gap[rows, pick, 1] - direction[pick, 1] * gap[rows, pick, 0]
        segments = owner[bounds]
        distance[:, segments] = best
        lateral[:, segments] = np.sign(cross) * best
        arc[:, segments] = self.piece_offset[pieces][pick] + along[rows, pick] * self.piece_length[pieces][pick]
        return distance, lateral, arc

    def to_dict(self) -> dict:
        succ = [[u, v] for u, v, r in self.graph.edges(data="relation") if r == "successor"]
        seen, neigh = set(), []
        for u, v, r in self.graph.edges(data="relation"):
            if r in _OPPOSITE and (v, u) not in seen:
                seen.add((u, v))
                neigh.append([u, v, r])
        return {"segments": [{"id": s, "polyline": self.graph.nodes[s]["polyline"].tolist(),
                              "turn": self.graph.nodes[s]["turn"]} for s in self.ids],
                "successors": succ, "neighbours": neigh}

    @classmethod
    def from_dict(cls, data: dict) -> "LaneMap":
        if not isinstance(data, dict) or "segments" not in data:
            raise ValidationError("map", "has no \"segments\" list", "see the format in qvision.problems.lanes.lanemap")
        try:
            repeated = sorted(sid for sid, count in Counter(str(s["id"]) for s in data["segments"]).items()
                              if count > 1)
            if repeated:
                raise ValidationError("map", f"has the segment id {repeated[0]!r} more than once "
                                      f"({len(repeated)} ids repeated)", "give every segment its own id")
            segments = {str(s["id"]): (s["polyline"], s.get("turn", "straight")) for s in data["segments"]}
            successors = [(str(u), str(v)) for u, v in data.get("successors", [])]
            neighbours = [(str(u), str(v), side) for u, v, side in data.get("neighbours", [])]
        except (KeyError, TypeError, ValueError) as error:
            raise ValidationError("map", f"is malformed ({type(error).__name__}: {error})",
                                  "see the format in qvision.problems.lanes.lanemap") from None
        return cls(segments, successors, neighbours)


def read_map(path: str | Path) -> LaneMap:
    return LaneMap.from_dict(read_json(path, "map", "give a lane map JSON file"))


def write_map(path: str | Path, lane_map: LaneMap) -> Path:
    path = Path(path)
    write_text_atomic(path, json.dumps(lane_map.to_dict()))
    return path
