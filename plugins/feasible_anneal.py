"""``feasible-anneal``: simulated annealing that never leaves the feasible space.

Penalty samplers walk through infeasible states and need a multiplier large enough to
come back, which raises the barriers between feasible states (about twice the
multiplier). This annealer moves only between feasible states, through the move set a
family supplies (its ``feasible_chains(reads, rng)`` method, returning
:class:`qvision.moves.FeasibleChains`: swap moves for balanced k-means,
per-frame partial-injection moves for frame assignment), so its energy is the objective
itself and no multiplier exists. All ``num_reads`` chains advance together: each step
proposes one move per chain and evaluates every chain's energy change from a running
``(reads, n)`` matrix of marginal objectives, a few vectorised products per step.
"""

from __future__ import annotations

import math

import numpy as np

from qvision.errors import UnsupportedProblemError
from qvision.interrupt import deferred_interrupt, read_progress
from qvision.moves import MAX_FLIPS
from qvision.params import Float, Int, Seq
from qvision.plugins_api.annealing import ANNEALING_PARAMETERS
from qvision.plugins_api.budget import BudgetError, ProblemSize, duration, magnitude
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.problem import Problem
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver

# Dense symmetric couplings up to this many variables (8 bytes each: 400 MB at the limit).
MAX_DENSE_VARIABLES = 7000
# The marginal matrix and the dense couplings must fit in memory.
MAX_BYTES = 4 * 2**30
# Measured here: about 1.5e8 chain-variable updates per second of the marginal matrix.
UPDATES_PER_SECOND = 1.5e8


def default_beta_range(deltas: np.ndarray) -> tuple[float, float]:
    """Hot end: the median uphill move is accepted half the time; cold end: the smallest
    5 % of uphill moves are accepted 1 % of the time (dwave-samplers' rule of thumb, on
    the energy changes of this move set rather than of single flips)."""
    uphill = np.abs(deltas[np.abs(deltas) > 1e-12])
    if not len(uphill):
        return 1.0, 1.0
    hot = math.log(2) / float(np.median(uphill))
    cold = math.log(100) / max(float(np.quantile(uphill, 0.05)), 1e-12)
    return hot, max(cold, hot)


def move_energy(marginal: np.ndarray, symmetric: np.ndarray, variables: np.ndarray,
                directions: np.ndarray) -> np.ndarray:
    """Objective change of one move per chain: ``Σ_k d_k m_k + Σ_{k<l} d_k d_l C̃_kl``.

    ``marginal`` is ``(reads, n)``, ``symmetric`` the ``(n, n)`` couplings ``C + Cᵀ``,
    ``variables`` and ``directions`` ``(reads, K)`` (direction 0 pads).
    """
    rows = np.arange(len(variables))[:, None]
    delta = (directions * marginal[rows, variables]).sum(axis=1)
    # The moved variables' couplings among themselves: one (reads, K, K) gather; the
    # symmetric matrix counts each pair twice and has a zero diagonal, hence the half.
    among = symmetric[variables[:, :, None], variables[:, None, :]]
    return delta + 0.5 * np.einsum("rk,rkl,rl->r", directions, among, directions)


class FeasibleAnnealSolver(Solver):
    """Constraint-preserving simulated annealing over a family's feasible move set."""

    name = "feasible-anneal"
    consumes = "problem"
    problem_types = (Problem,)
    summary = "simulated annealing by feasible moves only (swaps for k-means, per-frame moves for MOT)"
    sample_count_parameter = "num_reads"
    temperature_schedule = True
    parameters = {
        **ANNEALING_PARAMETERS,
        "num_reads": Int(100, low=1, doc="chains, annealed together"),
        "num_sweeps": Int(300, low=1, doc="sweeps per chain; a sweep is one move per item"),
        "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True, increasing=True,
                          doc="inverse temperatures at start and end (default: from the "
                              "energy changes of the move set)"),
    }

    @classmethod
    def check_problem(cls, problem) -> None:
        super().check_problem(problem)
        if not callable(getattr(problem, "feasible_chains", None)):
            raise UnsupportedProblemError(
                f"solver {cls.name!r} needs a family with a feasible move set; "
                f"{type(problem).__name__} has none (no feasible_chains method); use neal or scip")

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        if size.variables > MAX_DENSE_VARIABLES:
            raise BudgetError(f"feasible-anneal: {magnitude(size.variables)} variables exceed "
                              f"its dense coupling limit of {MAX_DENSE_VARIABLES:,}; use neal")
        memory = params["num_reads"] * size.variables * 8 + size.variables**2 * 8
        if memory > MAX_BYTES:
            raise BudgetError(f"feasible-anneal: {params['num_reads']:,} chains of "
                              f"{magnitude(size.variables)} variables need about "
                              f"{magnitude(memory / 2**30)} GiB; lower num_reads or use neal")
        items = size.items or size.variables
        seconds = (params["num_reads"] * params["num_sweeps"] * items * MAX_FLIPS
                   * size.variables / UPDATES_PER_SECOND)
        if seconds > params["budget_seconds"]:
            raise BudgetError(f"feasible-anneal: about {duration(seconds)} estimated, more than "
                              f"budget_seconds={params['budget_seconds']:g}; lower num_reads "
                              "or num_sweeps")

    def run(self, problem, program, *, num_reads: int, num_sweeps: int,
            beta_range: list[float] | None, seed: int | None, budget_seconds: float) -> Result:
        rng = np.random.default_rng(seed)
        chains = problem.feasible_chains(num_reads, rng)
        if chains.num_items == 0:  # nothing to move (an empty window): the one state there is
            return Result.from_samples(program, chains.samples(),
                                       info={"status": "sampled", "beta_range": None})
        symmetric = (program.couplings + program.couplings.T).toarray()
        z = chains.samples().astype(np.float64)
        marginal = z @ symmetric + program.linear        # m_k = Σ_u C̃_ku z_u + b_k, per chain
        if beta_range is None:
            probe = np.concatenate([move_energy(marginal, symmetric, *chains.propose(rng))
                                    for _ in range(20)])
            beta_range = default_beta_range(probe)
        betas = np.geomspace(beta_range[0], beta_range[1], num_sweeps)
        with deferred_interrupt() as interrupted, read_progress(num_sweeps, self.name) as tick:
            for beta in betas:
                for _ in range(chains.num_items):
                    variables, directions = chains.propose(rng)
                    delta = move_energy(marginal, symmetric, variables, directions)
                    accept = (delta <= 0) | (rng.random(num_reads) < np.exp(-beta * np.maximum(delta, 0)))
                    accept &= np.any(directions != 0, axis=1)
                    if accept.any():
                        chosen = np.flatnonzero(accept)
                        change = (directions[chosen, :, None] * symmetric[variables[chosen]]).sum(axis=1)
                        marginal[chosen] += change
                        chains.accept(accept)
                tick()
                if interrupted():
                    break  # leaving the block raises KeyboardInterrupt
        samples = chains.samples()
        return Result.from_samples(program, samples, info={
            "status": "sampled", "beta_range": [float(beta_range[0]), float(beta_range[1])]})


@hookimpl
def register_solvers(register):
    register(FeasibleAnnealSolver)
