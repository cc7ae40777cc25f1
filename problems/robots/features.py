"""Cost terms of thesis 5.2.7 from a game's raw inputs.

Tracklet boxes become field trajectories (foot points through the camera's ground
homography, then a constant-velocity Kalman smoother per tracklet, 5.2.3); the log's 1 Hz
self-localisation is linearly interpolated (5.4). Every term is a separate array so that
an ablation or a new weighting costs no recomputation.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from qvision.errors import ValidationError

from .game import Game, GameLog

__all__ = ["CostSettings", "CostTerms", "UNARY_TERMS", "PAIRWISE_TERMS", "TERMS", "field_trajectories",
           "trusted_reports", "build_costs", "fallen_episodes"]

UNARY_TERMS = ("loc", "team", "fallen", "duration")
PAIRWISE_TERMS = ("cont",)
TERMS = UNARY_TERMS + PAIRWISE_TERMS


@dataclass(frozen=True)
class CostSettings:
    """Scales and thresholds of the cost terms (the thesis leaves their values open).

    Attributes
    ----------
    loc_scale : metres of mean self-localisation error that cost 1 (``1 / β_loc``, eq. 5.4).
    loc_cap : metres at which one frame's self-localisation distance stops growing, so a
        divergence episode or a robot reporting the field centre costs a bounded amount
        (``None``: the thesis' plain mean).
    centre_radius : self-localisation messages within this many metres of the centre spot
        are read as no message (:func:`trusted_reports`; ``None`` keeps every message).
    duration_frames : ``μ`` of eq. 5.6: tracklets at least this long cost nothing.
    cont_frames : ``θ_cont`` of eq. 5.8, in frames.
    cont_scale : metres of extrapolation error that cost 1 (eq. 5.8).
    fallen_aspect, fallen_frames : a tracklet is fallen where its box is wider than
        ``fallen_aspect`` × its height for at least ``fallen_frames`` consecutive frames.
    fallen_slack : seconds of clock tolerance when matching fallen tracklets to events.
    process_noise, measurement_noise : the Kalman smoother's acceleration density
        (m²/s³) and foot-point variance (m²).
    """

    loc_scale: float = 3.0
    loc_cap: float | None = 2.0
    centre_radius: float | None = 0.25
    duration_frames: int = 60
    cont_frames: int = 90
    cont_scale: float = 3.0
    fallen_aspect: float = 1.0
    fallen_frames: int = 5
    fallen_slack: float = 1.0
    process_noise: float = 0.3
    measurement_noise: float = 0.01

    def __post_init__(self):
        if self.loc_cap is not None and not self.loc_cap > 0:
            raise ValidationError("loc_cap", f"is {self.loc_cap}", "use a positive distance in metres, or None")
        if self.centre_radius is not None and not self.centre_radius > 0:
            raise ValidationError("centre_radius", f"is {self.centre_radius}",
                                  "use a positive distance in metres, or None to keep every message")


@dataclass(frozen=True)
class CostTerms:
    """Unary terms ``(N, M)``, pairwise terms over tracklet pairs and the penalty mask; for
    the pieces of cut tracklets, each piece's share of its tracklet's boxes and the links
    between consecutive pieces (:func:`~.splitting.split_costs`)."""

    unary: dict[str, np.ndarray]
    pair_j: np.ndarray
    pair_k: np.ndarray
    pairwise: dict[str, np.ndarray]
    blocked: np.ndarray
    frames: list[np.ndarray] = field(repr=False)
    teams: np.ndarray = field(repr=False)
    share: np.ndarray | None = field(default=None, repr=False)
    links: np.ndarray | None = field(default=None, repr=False)


def _smooth(times: np.ndarray, points: np.ndarray, q: float, r: float):
    """Constant-velocity Rauch–Tung–Striebel smoother over one tracklet's observations:
    positions and velocities ``(T, 2)``. Both axes share the model, so they run together."""
    T = len(times)
    if T == 1:
        return points.copy(), np.zeros_like(points)
    mean = np.zeros((T, 2, 2))       # [step, axis, (position, velocity)]
    cov = np.zeros((T, 2, 2))
    pred_mean = np.zeros((T, 2, 2))
    pred_cov = np.zeros((T, 2, 2))
    m = np.column_stack([points[0], np.zeros(2)])
    P = np.array([[r, 0.0], [0.0, 1.0]])
    dts = np.diff(times, prepend=times[0])
    for k in range(T):
        dt = dts[k]
        F = np.array([[1.0, dt], [0.0, 1.0]])
        if k:
            Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
            m = m @ F.T
            P = F @ P @ F.T + Q
        pred_mean[k], pred_cov[k] = m, P
        S = P[0, 0] + r
        K = P[:, 0] / S
        m = m + np.outer(points[k] - m[:, 0], K)
        P = P - np.outer(K, P[0, :])
        mean[k], cov[k] = m, P
    for k in range(T - 2, -1, -1):
        dt = dts[k + 1]
        F = np.array([[1.0, dt], [0.0, 1.0]])
        C = cov[k] @ F.T @ np.linalg.inv(pred_cov[k + 1])
        mean[k] = mean[k] + (mean[k + 1] - pred_mean[k + 1]) @ C.T
        cov[k] = cov[k] + C @ (cov[k + 1] - pred_cov[k + 1]) @ C.T
    return mean[:, :, 0], mean[:, :, 1]


def trusted_reports(log: GameLog, settings: CostSettings | None = None) -> GameLog:
    """``log`` without the self-localisation messages that sit on the centre spot (within
    ``settings.centre_radius`` of the field's origin).

    A robot whose localisation has failed reports the centre of the field (thesis 5.4,
    sequence 8: a software malfunction made one team "often report their position to be in
    the center of field"). Read as positions, such messages pull every tracklet near the
    centre towards that team and push its robots' real tracklets away; read as no message,
    the robot's track is interpolated between the messages around them. A robot really
    standing on the spot loses only those messages, which its neighbours bridge. On
    development games 41-45 and 50-69 (1500 frames, shipped weights) this raised MPIR on
    every game with a field-centre team (+3.9 to +17.3 on tracker-made tracklets, +1.8 to
    +21.8 on pure ones); on the other 20 it changed MPIR by -0.11 on average (worst -1.38)
    on tracker-made tracklets and by +0.31 (worst -0.32) on pure ones.

    Examples
    --------
    >>> from qvision.problems.robots import GameSettings, generate_game
    >>> log = generate_game(11, GameSettings(frames=300, centre_team=1)).log
    >>> on_spot = int((np.hypot(*log.positions.T) <= 0.25).sum())
    >>> len(trusted_reports(log).times) == len(log.times) - on_spot > 0
    True
    """
    s = settings or CostSettings()
    if s.centre_radius is None:
        return log
    keep = np.linalg.norm(log.positions, axis=1) > s.centre_radius
    if keep.all():
        return log
    return replace(log, times=log.times[keep], robots=log.robots[keep], positions=log.positions[keep])


def field_trajectories(game: Game, settings: CostSettings | None = None):
    """Smoothed field positions and velocities of every box, ``(B, 2)`` each (5.2.3)."""
    s = settings or CostSettings()
    t = game.tracklets
    raw = game.camera.to_field(t.foot_points())
    position, velocity = np.empty_like(raw), np.empty_like(raw)
    bounds = t.bounds()
    times = game.frame_time(t.frame)
    for j in range(t.num_tracklets):
        rows = slice(bounds[j], bounds[j + 1])
        position[rows], velocity[rows] = _smooth(times[rows], raw[rows], s.process_noise, s.measurement_noise)
    return position, velocity


def fallen_episodes(game: Game, settings: CostSettings | None = None) -> np.ndarray:
    """``(k, 3)`` rows ``(tracklet, start s, end s)`` of runs of wide boxes (5.2.5)."""
    s = settings or CostSettings()
    t = game.tracklets
    wide = t.box[:, 2] > s.fallen_aspect * t.box[:, 3]
    # Runs of consecutive wide boxes within one tracklet, at consecutive frames.
    new_run = np.r_[True, (t.tracklet[1:] != t.tracklet[:-1]) | (t.frame[1:] != t.frame[:-1] + 1)
                    | ~wide[:-1]]
    run = np.cumsum(new_run) - 1
    rows = []
    for r in np.unique(run[wide]):
        members = np.flatnonzero((run == r) & wide)
        if len(members) >= s.fallen_frames:
            rows.append((t.tracklet[members[0]], *game.frame_time(t.frame[members[[0, -1]]])))
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def overlapping_pairs(frames: list[np.ndarray], num_frames: int) -> np.ndarray:
    """``(q, 2)`` tracklet pairs ``j < k`` that share a frame (eq. 5.3)."""
    lengths = np.array([len(f) for f in frames])
    incidence = sp.csr_matrix((np.ones(lengths.sum()), (np.repeat(np.arange(len(frames)), lengths),
                                                         np.concatenate(frames) if frames else [])),
                              shape=(len(frames), num_frames))
    shared = sp.triu(incidence @ incidence.T, k=1).tocoo()
    return np.column_stack([shared.row, shared.col]).astype(np.int64)


def build_costs(game: Game, settings: CostSettings | None = None, *, trajectories=None) -> CostTerms:
    """Every cost term of 5.2.7 and the penalty mask for ``game``; ``trajectories``: its
    boxes' :func:`field_trajectories`, when already computed (or smoothed over other
    tracklets, as for the pieces of cut ones)."""
    s = settings or CostSettings()
    t, log = game.tracklets, trusted_reports(game.log, s)
    N, M = log.num_robots, t.num_tracklets
    if M == 0:
        raise ValidationError("tracklets", "are empty", "give the tracker's boxes (tracklets.csv)")
    bounds = t.bounds()
    lengths = np.diff(bounds)
    times = game.frame_time(t.frame)
    position, velocity = trajectories or field_trajectories(game, s)

    # eq. 5.4: mean distance to each robot's interpolated self-localisation.
    distance = np.column_stack([np.linalg.norm(position - log.interpolate(i, times), axis=1) for i in range(N)])
    distance = np.nan_to_num(distance, nan=2 * s.loc_scale)  # a robot that never reported
    if s.loc_cap is not None:
        distance = np.minimum(distance, s.loc_cap)
    loc = (np.add.reduceat(distance, bounds[:-1], axis=0) / lengths[:, None]).T / s.loc_scale

    # eq. 5.5: mean jersey probabilities.
    mean_prob = np.add.reduceat(t.team_prob, bounds[:-1], axis=0) / lengths[:, None]
    team = 1.0 - mean_prob[:, log.teams].T

    # Fallen tracklets matched to logged fallen events: cost 1 on the robots that did not fall.
    fallen = np.zeros((N, M))
    episodes = fallen_episodes(game, s)
    if len(episodes) and len(log.fallen):
        hit = ((episodes[:, None, 1] <= log.fallen[None, :, 2] + s.fallen_slack)
               & (log.fallen[None, :, 1] - s.fallen_slack <= episodes[:, None, 2]))
        e, f = np.nonzero(hit)
        matched = np.zeros((N, M), dtype=bool)
        matched[log.fallen[f, 0].astype(int), episodes[e, 0].astype(int)] = True
        fallen[:, matched.any(axis=0)] = 1.0
        fallen[matched] = 0.0

    # eq. 5.6
    duration = np.broadcast_to(np.minimum(1.0, s.duration_frames / lengths), (N, M)).copy()

    # eq. 5.7–5.8: constant-velocity extrapolation from j's end to k's start.
    start, end = t.frame[bounds[:-1]], t.frame[bounds[1:] - 1]
    order = np.argsort(start, kind="stable")
    lo = np.searchsorted(start[order], end + 1, "left")
    hi = np.searchsorted(start[order], end + s.cont_frames, "left")  # 0 < t_k - t_j < θ
    counts = hi - lo
    pj = np.repeat(np.arange(M), counts)
    pk = order[np.repeat(lo, counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)]
    gap = (start[pk] - end[pj]) / game.fps
    predicted = position[bounds[1:] - 1][pj] + gap[:, None] * velocity[bounds[1:] - 1][pj]
    cont = np.linalg.norm(predicted - position[bounds[:-1]][pk], axis=1) / s.cont_scale

    # Penalties: a robot off the field owns no tracklet seen meanwhile.
    blocked = np.zeros((N, M), dtype=bool)
    for robot, t0, t1 in log.penalties:
        inside = (times >= t0) & (times < t1)
        blocked[int(robot), np.unique(t.tracklet[inside])] = True

    return CostTerms({"loc": loc, "team": team, "fallen": fallen, "duration": duration}, pj, pk,
                     {"cont": cont}, blocked, t.frames_of(), log.teams.copy())
