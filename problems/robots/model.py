"""Tracklet-to-robot assignment (thesis 5.2.6, eq. 5.1–5.3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from qvision.errors import ValidationError
from qvision.plugins_api.budget import ProblemSize
from qvision.plugins_api.problem import Problem
from qvision.program import BinaryProgram
from qvision.program.builder import ProgramBuilder

from .features import PAIRWISE_TERMS, TERMS, UNARY_TERMS, CostTerms, overlapping_pairs

__all__ = ["TrackletAssignment", "Identification", "check_weights"]


def check_weights(weights, offset, terms=TERMS) -> tuple[dict[str, float], float]:
    """Weights as non-negative floats summing to 1 over ``terms``, and a negative offset."""
    if not isinstance(weights, dict):
        raise ValidationError("weights", f"is a {type(weights).__name__}", "give a dict term -> weight")
    unknown = sorted(set(weights) - set(terms))
    if unknown:
        raise ValidationError("weights", f"names unknown term {unknown[0]!r}", f"use terms of {', '.join(terms)}")
    out = {name: float(weights.get(name, 0.0)) for name in terms}
    values = np.array(list(out.values()))
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValidationError("weights", "holds a negative or non-finite weight",
                              "use non-negative weights (5.2.8)")
    if abs(values.sum() - 1) > 1e-6:
        raise ValidationError("weights", f"sum to {values.sum():.6g}", "normalise them to sum to 1 (5.2.8)")
    if not np.isfinite(offset) or offset >= 0:
        raise ValidationError("offset", f"is {offset!r}", "use a negative offset O_u, so that assigning "
                              "nothing is not optimal (5.2.6)")
    return out, float(offset)


@dataclass(frozen=True)
class Identification:
    """Decoded answer: the robot of every tracklet (``-1``: not assigned to any robot)."""

    robot: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"robot": self.robot.tolist()}


def _matrix(array, shape, name, fix="give one value per robot and tracklet") -> np.ndarray:
    out = np.asarray(array, dtype=np.float64)
    if out.shape != shape:
        raise ValidationError(name, f"has shape {out.shape}, expected {shape}", fix)
    if not np.all(np.isfinite(out)):
        raise ValidationError(name, "contains NaN or infinite values", "repair the cost inputs")
    return out


class TrackletAssignment(Problem):
    """Assign tracklets to robot tracks (thesis 5.2.6).

    Variable ``(i, j)`` puts tracklet ``j`` on robot ``i``; it exists only where robot
    ``i`` is not penalised during tracklet ``j`` (``blocked``: fixed to 0).

    Objective (5.1): ``Σ_ij x_ij (O_u + Σ_l w_l c^l_ij) + Σ_i Σ_(j,k) x_ij x_ik Σ_p w_p c^p_jk``.
    Constraints: ``tracklet[j]`` — each tracklet on at most one robot (5.2); ``overlap[i,j,k]``
    — tracklets sharing a frame never on one robot (5.3). Both are pairwise exclusions, so
    every solver reads the same program: the MIQP solvers as rows ``x + x' <= 1`` (SCIP
    merges a tracklet's rows into one clique), the samplers as exact quadratic penalties
    (no slack variables).

    Parameters
    ----------
    teams : (N,) int
        Team of each robot (0 home, 1 away).
    frames : sequence of M int arrays
        Frame set ``T_j`` of each tracklet.
    unary : dict name -> (N, M) array
        Unary cost terms ``c^l`` (see :data:`UNARY_TERMS`).
    pair_j, pair_k : (P,) int arrays
        Tracklet pairs of the pairwise terms.
    pairwise : dict name -> (P,) array
        Pairwise cost terms ``c^p_jk`` (see :data:`PAIRWISE_TERMS`).
    weights : dict name -> float
        Non-negative, summing to 1 over the terms given.
    offset : float
        ``O_u``, negative.
    blocked : (N, M) bool, optional
        Robot ``i`` is penalised while tracklet ``j`` is seen.
    fixed_cost : (N, M) array, optional
        Weighted costs added to the unary term as they are: what tracklets decided outside
        this problem contribute (the windowed mode's context, see :meth:`restricted`).
    share : (M,) array in (0, 1], optional
        Scale of each tracklet's unary term ``O_u + Σ_l w_l c^l_ij``: a piece of a cut
        tracklet weighs its share of the tracklet's boxes, so pieces kept on one robot cost
        what the whole tracklet costs (:func:`~.splitting.split_costs`). Default: 1.
    links : (L, 2) int array, optional
        Consecutive pieces ``(p, q)`` of one cut tracklet. Each link adds
        ``cut_cost / 2 · Σ_i (x_ip − x_iq)²`` to eq. 5.1: nothing when both pieces are on one
        robot (or both unassigned), ``cut_cost`` when they are on two robots, half of it when
        one of them is unassigned.
    cut_cost : float, optional
        The price of a cut, in units of eq. 5.1 (non-negative).
    """

    kind = "tracklet-assignment"

    def __init__(self, teams, frames, unary, pair_j, pair_k, pairwise, weights, offset, blocked=None,
                 fixed_cost=None, share=None, links=None, cut_cost=0.0):
        self.teams = np.asarray(teams, dtype=np.int64).reshape(-1)
        if self.teams.size == 0 or not np.all(np.isin(self.teams, (0, 1))):
            raise ValidationError("teams", "is empty or names a team other than 0 and 1",
                                  "give each robot's team: 0 (home) or 1 (away)")
        self.frames = []
        for j, f in enumerate(frames):
            f = np.asarray(f)
            if f.size == 0:
                raise ValidationError("frames", f"tracklet {j} has no frames", "drop empty tracklets")
            if not np.issubdtype(f.dtype, np.integer) and not np.all(f == np.round(f)):
                raise ValidationError("frames", f"tracklet {j} has a non-integer frame", "give frame numbers")
            self.frames.append(np.unique(f.astype(np.int64)))
        if not self.frames:
            raise ValidationError("frames", "are empty", "give at least one tracklet")
        if min(f.min() for f in self.frames) < 0:
            raise ValidationError("frames", "hold a negative frame", "number frames from 0")
        N, M = len(self.teams), len(self.frames)
        unknown = sorted(set(unary) - set(UNARY_TERMS)) + sorted(set(pairwise) - set(PAIRWISE_TERMS))
        if unknown:
            raise ValidationError("unary/pairwise", f"names unknown term {unknown[0]!r}",
                                  f"use terms of {', '.join(TERMS)}")
        self.unary = {name: _matrix(c, (N, M), f"unary[{name!r}]") for name, c in unary.items()}
        self.pair_j = np.asarray(pair_j, dtype=np.int64).reshape(-1)
        self.pair_k = np.asarray(pair_k, dtype=np.int64).reshape(-1)
        if len(self.pair_j) != len(self.pair_k) or (len(self.pair_j) and (
                min(self.pair_j.min(), self.pair_k.min()) < 0 or max(self.pair_j.max(), self.pair_k.max()) >= M
                or np.any(self.pair_j == self.pair_k))):
            raise ValidationError("pair_j/pair_k", f"are not pairs of distinct tracklets in 0..{M - 1}",
                                  "give equal-length index arrays of tracklet pairs")
        P = len(self.pair_j)
        self.pairwise = {name: _matrix(c, (P,), f"pairwise[{name!r}]") for name, c in pairwise.items()}
        self.weights, self.offset = check_weights(weights, offset, tuple(self.unary) + tuple(self.pairwise))
        self.blocked = np.zeros((N, M), dtype=bool) if blocked is None else np.asarray(blocked, dtype=bool)
        if self.blocked.shape != (N, M):
            raise ValidationError("blocked", f"has shape {self.blocked.shape}, expected {(N, M)}",
                                  "give one flag per robot and tracklet")
        self.fixed_cost = None if fixed_cost is None else _matrix(fixed_cost, (N, M), "fixed_cost")
        self.share = None if share is None else _matrix(share, (M,), "share", "give one share per tracklet")
        if self.share is not None and np.any((self.share <= 0) | (self.share > 1)):
            raise ValidationError("share", "holds a value outside (0, 1]", "give each piece's share of its "
                                  "tracklet's boxes (1 for a tracklet that is not cut)")
        self.links = np.zeros((0, 2), dtype=np.int64) if links is None else \
            np.asarray(links, dtype=np.int64).reshape(-1, 2)
        if len(self.links) and (self.links.min() < 0 or self.links.max() >= M
                                or np.any(self.links[:, 0] == self.links[:, 1])):
            raise ValidationError("links", f"are not pairs of distinct tracklets in 0..{M - 1}",
                                  "give consecutive pieces of one tracklet as (L, 2) indices")
        self.cut_cost = float(cut_cost)
        if not np.isfinite(self.cut_cost) or self.cut_cost < 0:
            raise ValidationError("cut_cost", f"is {cut_cost!r}", "use a non-negative price per cut")
        self.overlaps = overlapping_pairs(self.frames, max(f.max() for f in self.frames) + 1)
        self.variable_index = np.full((N, M), -1, dtype=np.int64)
        free = ~self.blocked
        self.variable_index[free] = np.arange(free.sum())

    @classmethod
    def from_costs(cls, costs: CostTerms, weights, offset, *, terms=None, penalties: bool = True,
                   cut_cost: float | None = None):
        """The problem of a game's cost terms; ``terms`` keeps a subset (ablation) and
        ``penalties=False`` drops the penalty constraints. Costs of cut tracklets
        (:func:`~.splitting.split_costs`) carry their shares and links; ``cut_cost`` prices a
        cut (default :data:`~.defaults.CUT_COST`)."""
        from .defaults import CUT_COST

        terms = TERMS if terms is None else tuple(terms)
        return cls(costs.teams, costs.frames, {k: v for k, v in costs.unary.items() if k in terms},
                   costs.pair_j, costs.pair_k, {k: v for k, v in costs.pairwise.items() if k in terms},
                   weights, offset, costs.blocked if penalties else None, share=costs.share, links=costs.links,
                   cut_cost=CUT_COST if cut_cost is None else cut_cost)

    def restricted(self, keep, fixed) -> "TrackletAssignment":
        """The problem over tracklets ``keep`` given the robots of decided tracklets.

        ``fixed`` is a robot per tracklet of this problem (``-1``: undecided or left
        unassigned). A kept tracklet may not join a robot whose decided tracklet overlaps it
        (5.3), and pays the pairwise costs it would have with that robot's decided tracklets;
        energies of the restricted problem plus the decided part equal eq. 5.1 of the whole.
        A kept piece linked to a piece outside ``keep`` pays half the cut cost for its own
        assignment and, where that piece is decided, the other half unless they share a
        robot (the decided side paid its half): summed over the windows, each link costs what
        eq. 5.1 says.
        """
        keep = np.asarray(keep, dtype=np.int64)
        fixed = np.asarray(fixed, dtype=np.int64)
        position = np.full(self.num_tracklets, -1)
        position[keep] = np.arange(len(keep))
        N = self.num_robots
        blocked = self.blocked[:, keep].copy()
        context = np.zeros((N, len(keep))) if self.fixed_cost is None else self.fixed_cost[:, keep].copy()
        for a, b, cost in ((self.pair_j, self.pair_k, self.pair_cost()), (self.pair_k, self.pair_j, self.pair_cost()),
                           (self.overlaps[:, 0], self.overlaps[:, 1], None), (self.overlaps[:, 1], self.overlaps[:, 0], None)):
            touch = (fixed[a] >= 0) & (position[b] >= 0)
            if cost is None:
                blocked[fixed[a][touch], position[b][touch]] = True
            else:
                np.add.at(context, (fixed[a][touch], position[b][touch]), cost[touch])
        half = self.cut_cost / 2
        for a, b in ((self.links[:, 0], self.links[:, 1]), (self.links[:, 1], self.links[:, 0])):
            outside = (position[a] < 0) & (position[b] >= 0)
            np.add.at(context, (slice(None), position[b][outside]), half)
            decided = outside & (fixed[a] >= 0)
            np.add.at(context, (fixed[a][decided], position[b][decided]), -self.cut_cost)
        inner = (position[self.pair_j] >= 0) & (position[self.pair_k] >= 0)
        linked = (position[self.links] >= 0).all(axis=1)
        return TrackletAssignment(self.teams, [self.frames[j] for j in keep],
                                  {k: v[:, keep] for k, v in self.unary.items()},
                                  position[self.pair_j][inner], position[self.pair_k][inner],
                                  {k: v[inner] for k, v in self.pairwise.items()},
                                  self.weights, self.offset, blocked, context,
                                  share=None if self.share is None else self.share[keep],
                                  links=position[self.links[linked]], cut_cost=self.cut_cost)

    @property
    def num_robots(self) -> int:
        return len(self.teams)

    @property
    def num_tracklets(self) -> int:
        return len(self.frames)

    @property
    def num_variables(self) -> int:
        return int((~self.blocked).sum())

    def unary_cost(self) -> np.ndarray:
        """``share_j (O_u + Σ_l w_l c^l_ij)`` plus the fixed costs, ``(N, M)``."""
        out = np.full((self.num_robots, self.num_tracklets), self.offset)
        for name, c in self.unary.items():
            out += self.weights[name] * c
        if self.share is not None:
            out *= self.share
        if self.fixed_cost is not None:
            out += self.fixed_cost
        return out

    def link_cost(self, robot) -> float:
        """The links' part of eq. 5.1 for a robot per tracklet, case by case."""
        p, q = robot[self.links[:, 0]], robot[self.links[:, 1]]
        apart = (p >= 0) & (q >= 0) & (p != q)
        one = (p >= 0) != (q >= 0)
        return self.cut_cost * (int(apart.sum()) + 0.5 * int(one.sum()))

    def pair_cost(self) -> np.ndarray:
        """``Σ_p w_p c^p_jk`` per listed pair."""
        out = np.zeros(len(self.pair_j))
        for name, c in self.pairwise.items():
            out += self.weights[name] * c
        return out

    def _per_robot_pairs(self, j, k):
        """Variable columns ``(a, b, robot)`` of pairs ``(j, k)`` on every robot holding both."""
        N = self.num_robots
        a = self.variable_index[:, j].T.ravel()  # (pairs × robots)
        b = self.variable_index[:, k].T.ravel()
        pair = np.repeat(np.arange(len(j)), N)
        robot = np.tile(np.arange(N), len(j))
        both = (a >= 0) & (b >= 0)
        return a[both], b[both], pair[both], robot[both]

    def size_estimate(self) -> ProblemSize:
        n, N = self.num_variables, self.num_robots
        pairs = len(self.pair_j) + len(self.overlaps) + len(self.links)
        return ProblemSize(n, N * pairs + self.num_tracklets * N * (N - 1) // 2, None, items=self.num_tracklets)

    def compile(self) -> BinaryProgram:
        n, N, M = self.num_variables, self.num_robots, self.num_tracklets
        free_i, free_j = np.nonzero(~self.blocked)
        # a link's cut_cost/2 · Σ_i (x_ip − x_iq)²: half the cost on each piece's variables,
        # less the whole cost where both pieces are on one robot
        degree = np.bincount(self.links.ravel(), minlength=M)
        linear = self.unary_cost()[free_i, free_j] + self.cut_cost / 2 * degree[free_j]
        a, b, pair, _ = self._per_robot_pairs(self.pair_j, self.pair_k)
        la, lb, _, _ = self._per_robot_pairs(self.links[:, 0], self.links[:, 1])
        quadratic = sp.csr_matrix((np.r_[self.pair_cost()[pair], np.full(len(la), -self.cut_cost)],
                                   (np.r_[a, la], np.r_[b, lb])), shape=(n, n))

        # 5.2: pairs of robots on one tracklet; 5.3: overlapping tracklets on one robot.
        ia, ib = np.triu_indices(N, 1)
        ta = self.variable_index[ia].T.ravel()
        tb = self.variable_index[ib].T.ravel()
        tj = np.repeat(np.arange(M), len(ia))
        keep = (ta >= 0) & (tb >= 0)
        oa, ob, opair, orobot = self._per_robot_pairs(self.overlaps[:, 0], self.overlaps[:, 1])
        exclusions = np.vstack([np.column_stack([ta[keep], tb[keep]]), np.column_stack([oa, ob])])
        names = [f"tracklet[{j},{i},{k}]" for j, i, k in zip(tj[keep], np.tile(ia, M)[keep], np.tile(ib, M)[keep])]
        names += [f"overlap[{r},{self.overlaps[p, 0]},{self.overlaps[p, 1]}]" for r, p in zip(orobot, opair)]
        labels = list(zip(free_i.tolist(), free_j.tolist()))
        implied = self._clique_rows()
        return (ProgramBuilder(labels)
                .objective(quadratic, linear)
                .exclude(exclusions, names=names)
                .implied(implied, 1)
                .hints(feasible_point=np.zeros(n))
                .build())

    def _clique_rows(self) -> sp.csr_matrix:
        """The exclusions as clique rows ``Σ x <= 1`` for the MIQP solvers: one per tracklet
        (5.2) and, per robot, one per locally maximal set of tracklets seen in one frame
        (5.3; every overlapping pair shares such a frame). Their LP relaxation is far tighter
        than the pairwise rows'."""
        N, M, vi = self.num_robots, self.num_tracklets, self.variable_index
        lengths = np.array([len(f) for f in self.frames])
        seen = sp.csr_matrix((np.ones(lengths.sum()), (np.concatenate(self.frames), np.repeat(np.arange(M), lengths))))
        size = np.diff(seen.indptr)
        common = np.asarray(seen[:-1].multiply(seen[1:]).sum(axis=1)).ravel()  # |S_f ∩ S_f+1|
        within_next = np.r_[common == size[:-1], False]
        strictly_within_previous = np.r_[False, (common == size[1:]) & (size[1:] < size[:-1])]
        frames = seen[(size >= 2) & ~within_next & ~strictly_within_previous].tocoo()
        row = np.concatenate([np.repeat(np.arange(M), N), (frames.row[:, None] * N + np.arange(N) + M).ravel()])
        col = np.concatenate([vi.T.ravel(), vi[:, frames.col].T.ravel()])
        keep = col >= 0
        rows = sp.csr_matrix((np.ones(keep.sum()), (row[keep], col[keep])),
                             shape=(M + frames.shape[0] * N, self.num_variables))
        return rows[np.diff(rows.indptr) >= 2]

    def decode(self, sample) -> Identification:
        z = np.asarray(sample).reshape(-1)
        robot = np.full(self.num_tracklets, -1, dtype=np.int64)
        free_i, free_j = np.nonzero(~self.blocked)
        on = z > 0.5
        robot[free_j[on]] = free_i[on]  # a feasible sample sets at most one robot per tracklet
        return Identification(robot)

    def encode(self, robot) -> np.ndarray:
        """The sample of a robot per tracklet (``-1``: unassigned); refuses a blocked pair."""
        robot = np.asarray(robot, dtype=np.int64).reshape(-1)
        if robot.shape != (self.num_tracklets,) or robot.min(initial=0) < -1 or robot.max(initial=0) >= self.num_robots:
            raise ValidationError("robot", f"is not one robot id in -1..{self.num_robots - 1} per tracklet",
                                  "give -1 for an unassigned tracklet")
        z = np.zeros(self.num_variables)
        on = np.flatnonzero(robot >= 0)
        index = self.variable_index[robot[on], on]
        if np.any(index < 0):
            raise ValidationError("robot", "puts a tracklet on a robot penalised meanwhile",
                                  "leave that tracklet unassigned or on another robot")
        z[index] = 1
        return z

    def energy_of(self, robot) -> float:
        """Eq. 5.1 for a robot per tracklet, straight from the definition (no program)."""
        robot = np.asarray(robot)
        on = np.flatnonzero(robot >= 0)
        unary = float(self.unary_cost()[robot[on], on].sum())
        same = (robot[self.pair_j] >= 0) & (robot[self.pair_j] == robot[self.pair_k])
        return unary + float(self.pair_cost()[same].sum()) + self.link_cost(robot)

    def is_valid(self, robot) -> bool:
        """Constraints 5.2 (one robot per tracklet holds by construction), 5.3 and the penalties."""
        robot = np.asarray(robot)
        on = robot >= 0
        if np.any(self.blocked[robot[on], np.flatnonzero(on)]):
            return False
        j, k = self.overlaps[:, 0], self.overlaps[:, 1]
        return not np.any((robot[j] >= 0) & (robot[j] == robot[k]))

    def item_answer(self, sample) -> np.ndarray:
        return self.decode(sample).robot

    def answer_to_dict(self, answer: Identification) -> Any:
        return answer.to_dict()

    def to_dict(self) -> dict[str, Any]:
        return {"teams": self.teams, "frames": [f.tolist() for f in self.frames],
                "unary": {k: v for k, v in self.unary.items()}, "pair_j": self.pair_j, "pair_k": self.pair_k,
                "pairwise": {k: v for k, v in self.pairwise.items()}, "weights": self.weights,
                "offset": self.offset, "blocked": self.blocked, "fixed_cost": self.fixed_cost,
                "share": self.share, "links": self.links, "cut_cost": self.cut_cost}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrackletAssignment":
        return cls(data["teams"], data["frames"], data["unary"], data["pair_j"], data["pair_k"],
                   data["pairwise"], data["weights"], data["offset"], data.get("blocked"),
                   data.get("fixed_cost"), data.get("share"), data.get("links"), data.get("cut_cost", 0.0))

    @classmethod
    def generate(cls, *, seed: int | None = None, frames: int = 300, robots_per_team: int = 2,
                 weights: dict | None = None, offset: float | None = None) -> "TrackletAssignment":
        """A synthetic game's problem (see :func:`~.synthetic.generate_game`) with the shipped weights."""
        from .features import build_costs
        from .synthetic import GameSettings, generate_game
        from .weights import shipped_weights

        game = generate_game(seed, GameSettings(frames=frames, robots_per_team=robots_per_team))
        default_w, default_o = shipped_weights()
        return cls.from_costs(build_costs(game), weights or default_w, default_o if offset is None else offset)
