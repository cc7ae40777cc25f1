"""Synthetic urban lane maps and vehicle trajectories with ground truth (the Argoverse data
of thesis ch. 2 is not available here).

The map is a grid of signalised intersections joined by two-way roads with ``lanes``
lanes per direction (right-hand traffic), each lane cut into segments of about ``piece``
metres; at an intersection the leftmost lane connects to the road on the left, the
rightmost to the road on the right, and every lane straight on. A vehicle drives at a
steady speed, chooses a turn at each intersection, changes lanes to reach a turn lane (and
now and then for no reason), and is sampled at 10 Hz with Gaussian position noise. The
truth kept per sample: the segment it is on, its action, and each maneuver's start and end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvision.errors import ValidationError

from .lanemap import LaneMap

__all__ = ["ACTIONS", "UrbanMap", "urban_map", "Trajectory", "drive", "drive_many"]

ACTIONS = ("cruise", "turn_left", "turn_right", "lane_change_left", "lane_change_right")
CRUISE, TURN_LEFT, TURN_RIGHT, CHANGE_LEFT, CHANGE_RIGHT = range(5)


@dataclass
class Road:
    start: np.ndarray      # (2,) centre-line point where the lanes begin
    direction: np.ndarray  # (2,) unit vector of travel
    length: float
    lanes: list            # per lane (0 = leftmost): segment ids along the road
    end_node: tuple        # intersection the road leads to
    start_node: tuple


@dataclass
class UrbanMap:
    """A generated map: the lane graph and the road structure the driver model uses."""

    lane_map: LaneMap
    roads: list
    connectors: dict       # (road_in, road_out, lane) -> (segment id, turn, polyline)
    lane_width: float

    def lane_point(self, road: int, x: np.ndarray, lane: np.ndarray) -> np.ndarray:
        """Points at arc length ``x`` along ``road``, ``lane`` lanes (float) from the left."""
        r = self.roads[road]
        normal = np.array([-r.direction[1], r.direction[0]])
        offset = -(np.asarray(lane, dtype=float) + 0.5) * self.lane_width
        return r.start[None] + np.asarray(x)[:, None] * r.direction[None] + offset[:, None] * normal[None]


def _bezier(a, control, b, points: int = 9) -> np.ndarray:
    t = np.linspace(0, 1, points)[:, None]
    return (1 - t) ** 2 * a + 2 * (1 - t) * t * control + t ** 2 * b


def urban_map(blocks: tuple[int, int] = (3, 3), *, spacing: float = 100.0, lanes: int = 2,
              lane_width: float = 3.5, piece: float = 25.0, radius: float = 12.0) -> UrbanMap:
    """A grid of ``blocks`` intersections ``spacing`` metres apart (see the module docstring)."""
    nx_, ny_ = blocks
    if nx_ < 1 or ny_ < 1 or nx_ * ny_ < 2:
        raise ValidationError("blocks", f"is {blocks}", "use at least two intersections, e.g. (3, 3)")
    if lanes < 1 or lane_width <= 0 or piece <= 0 or not 0 < 2 * radius < spacing:
        raise ValidationError("lanes/lane_width/piece/radius", "do not fit the spacing",
                              "use lanes >= 1, positive sizes and 2 * radius < spacing")
    nodes = {(i, j): np.array([i * spacing, j * spacing]) for i in range(nx_) for j in range(ny_)}
    segments, successors, neighbours, roads = {}, [], [], []
    for a, pa in nodes.items():
        for b, pb in nodes.items():
            if abs(a[0] - b[0]) + abs(a[1] - b[1]) != 1:
                continue
            u = (pb - pa) / np.linalg.norm(pb - pa)
            length = float(np.linalg.norm(pb - pa) - 2 * radius)
            k = max(1, int(round(length / piece)))
            r = len(roads)
            road = Road(pa + u * radius, u, length, [], b, a)
            roads.append(road)
            cuts = np.linspace(0, length, k + 1)
            for lane in range(lanes):
                ids = []
                for p in range(k):
                    sid = f"r{r}l{lane}p{p}"
                    ends = np.array([cuts[p], cuts[p + 1]])
                    segments[sid] = (np.vstack([road.start + e * u for e in ends])
                                     + -(lane + 0.5) * lane_width * np.array([-u[1], u[0]]), "straight")
                    if ids:
                        successors.append((ids[-1], sid))
                    ids.append(sid)
                road.lanes.append(ids)
            for lane in range(lanes - 1):
                neighbours += [(road.lanes[lane][p], road.lanes[lane + 1][p], "right") for p in range(k)]
    connectors = {}
    for i, rin in enumerate(roads):
        for o, rout in enumerate(roads):
            if rout.start_node != rin.end_node or rout.end_node == rin.start_node:
                continue
            cross = rin.direction[0] * rout.direction[1] - rin.direction[1] * rout.direction[0]
            turn = "straight" if abs(cross) < 1e-9 else "left" if cross > 0 else "right"
            chosen = range(lanes) if turn == "straight" else [0] if turn == "left" else [lanes - 1]
            for lane in chosen:
                a = segments[rin.lanes[lane][-1]][0][-1]
                b = segments[rout.lanes[lane][0]][0][0]
                if turn == "straight":
                    line = np.vstack([a, b])
                else:  # control point where the two lane lines cross
                    m = np.column_stack([rin.direction, -rout.direction])
                    t = np.linalg.solve(m, b - a)[0]
                    line = _bezier(a, a + t * rin.direction, b)
                sid = f"c{i}-{o}l{lane}"
                segments[sid] = (line, turn)
                successors += [(rin.lanes[lane][-1], sid), (sid, rout.lanes[lane][0])]
                connectors[(i, o, lane)] = (sid, turn, line)
    return UrbanMap(LaneMap(segments, successors, neighbours), roads, connectors, lane_width)


@dataclass
class Trajectory:
    """Noisy positions ``(T, 2)`` at 10 Hz with their truth: segment ids, actions (indices
    into :data:`ACTIONS`) and maneuvers ``(action, first step, last step)``."""

    positions: np.ndarray
    segments: list
    actions: np.ndarray
    maneuvers: list
    dt: float = 0.1


def _smooth(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def _plan_road(world: UrbanMap, rng: np.random.Generator, road: int, lane: int, v: float, offset: float,
               turn_share: float, lane_change_rate: float):
    """``(next road, turn, target lane, lane change or None)`` of one road: the turn at its
    end, the lane that turn needs, and where the change to it begins and how long it takes."""
    r, lanes = world.roads[road], len(world.roads[0].lanes)
    options = sorted({(o, turn) for (i, o, _), (_, turn, _) in world.connectors.items() if i == road})
    turns = [o for o in options if o[1] != "straight"]
    straight = [o for o in options if o[1] == "straight"]
    pick = turns if turns and (not straight or rng.random() < turn_share) else straight
    nxt, turn = pick[int(rng.integers(len(pick)))]
    target = 0 if turn == "left" else lanes - 1 if turn == "right" else lane
    if turn == "straight" and lanes > 1 and rng.random() < lane_change_rate:
        target = lane + 1 if lane == 0 else lane - 1
    first = (-offset if offset < 0 else 0.0) + 5.0   # where a change may begin on this road
    change = None
    if target != lane:
        span = v * rng.uniform(3.0, 5.0)
        room = r.length - 8.0 - span - first
        if room < 0:
            if turn == "straight":
                target = lane                      # no time for an optional change
            elif straight:
                (nxt, turn), target = straight[0], lane
            else:                                  # a corner: squeeze the change in
                span, room = max(r.length - 8.0 - first, 5.0), 0.0
        if target != lane:
            change = (first + rng.uniform(0, room), span)
    return nxt, turn, target, change


def drive(world: UrbanMap, rng: np.random.Generator, *, steps: int = 50, dt: float = 0.1,
          noise: float = 0.3, speed: tuple[float, float] = (7.0, 13.0),
          lane_change_rate: float = 0.3, turn_share: float = 0.5) -> Trajectory:
    """One vehicle for ``steps`` samples (see the module docstring).

    At each road the driver picks the turn at its end (``turn_share`` of the time a turn
    where one exists, else straight on), changes to the lane that turn needs, and on other
    roads changes lanes with probability ``lane_change_rate``; a change takes 3–5 s.
    """
    if steps < 1 or dt <= 0 or noise < 0:
        raise ValidationError("steps/dt/noise", f"are {steps}/{dt}/{noise}", "use steps >= 1, dt > 0, noise >= 0")
    lanes = len(world.roads[0].lanes)
    v = rng.uniform(*speed)
    travel = v * dt * np.arange(steps)                 # arc length of every sample
    road = int(rng.integers(len(world.roads)))
    lane = int(rng.integers(lanes))
    x0 = rng.uniform(0, 0.6 * world.roads[road].length)
    positions = np.zeros((steps, 2))
    segment_of = np.full(steps, "", dtype=object)
    actions = np.zeros(steps, dtype=np.int64)
    done, offset = 0, -x0                              # arc length where the current leg starts
    while done < steps:
        r = world.roads[road]
        nxt, turn, target, change = _plan_road(world, rng, road, lane, v, offset, turn_share,
                                               lane_change_rate)
        here = np.flatnonzero((travel - offset >= 0) & (travel - offset < r.length))
        x = travel[here] - offset
        if change is None:
            lateral = np.full(len(x), float(lane))
        else:
            lateral = lane + (target - lane) * _smooth((x - change[0]) / change[1])
        positions[here] = world.lane_point(road, x, lateral)
        pieces = len(r.lanes[0])
        piece = np.minimum((x / r.length * pieces).astype(int), pieces - 1)
        on_lane = np.rint(lateral).astype(int)
        segment_of[here] = np.array(r.lanes, dtype=object)[on_lane, piece]
        if change is not None:
            moving = (x >= change[0]) & (x <= change[0] + change[1])
            actions[here[moving]] = CHANGE_LEFT if target < lane else CHANGE_RIGHT
        done += len(here)
        lane = target
        offset += r.length
        # through the intersection
        sid, turn, line = world.connectors[(road, nxt, lane)]
        pieces_len = np.linalg.norm(np.diff(line, axis=0), axis=1)
        cum = np.concatenate([[0], np.cumsum(pieces_len)])
        here = np.flatnonzero((travel - offset >= 0) & (travel - offset < cum[-1]))
        x = travel[here] - offset
        positions[here] = np.column_stack([np.interp(x, cum, line[:, 0]), np.interp(x, cum, line[:, 1])])
        segment_of[here] = sid
        actions[here] = {"straight": CRUISE, "left": TURN_LEFT, "right": TURN_RIGHT}[turn]
        done += len(here)
        offset += cum[-1]
        road = nxt
    positions = positions + rng.normal(0, noise, positions.shape)
    return Trajectory(positions, segment_of.tolist(), actions, _maneuvers(actions), dt)


def _maneuvers(actions: np.ndarray) -> list:
    """``(action, first, last)`` of every run of a non-cruise action."""
    change = np.flatnonzero(np.diff(actions)) + 1
    starts = np.r_[0, change]
    ends = np.r_[change - 1, len(actions) - 1]
    return [(int(actions[s]), int(s), int(e)) for s, e in zip(starts, ends) if actions[s] != CRUISE]


def drive_many(world: UrbanMap, count: int, *, seed: int | None = None, progress: bool = False,
               **kwargs) -> list[Trajectory]:
    """``count`` trajectories from one seeded generator (see :func:`drive`); ``progress``
    shows a bar on a terminal."""
    from qvision.progress import progress_bar

    rng = np.random.default_rng(seed)
    return [drive(world, rng, **kwargs) for _ in progress_bar(range(count), desc="trajectories", unit="trajectory",
                                                       leave=False, disable=None if progress else True)]
