"""``lagrange``: per-row penalty multipliers tuned from samples (eq. 6.13–6.17, 7.3.5).

Each penalty row ``i`` gets ``λ_i = λ_b + λ'_i + λ_margin``. For a sample ``z`` that violates
row ``i`` by ``v_i = G_i z − d_i``, the energy the violation saves is estimated by the
cheapest repair of that row alone: dropping the ``v_i`` surplus variables whose removal
costs least (``v_i > 0``), or adding the ``|v_i|`` cheapest missing ones (``v_i < 0``),
with each variable's marginal objective ``m_k = Σ_u w_ku z_u + b_k``. This is eq. 6.14's
``a_i`` (with the sign folded in) generalised to right-hand sides above one and to
under-filled rows, which k-means has. Eq. 6.17 then sets ``λ'_i = saved / v_i² − λ_b + ε``.
The thesis' ``λ_off`` is ``margin`` here: what is added to every row after tuning, to widen
the energy gap between feasible and infeasible states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qvision.errors import ValidationError
from qvision.params import Choice, Float, Int
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.solver import PostProcessor
from qvision.program import BinaryProgram
from qvision.program.sparse import row_entries


def needed_multipliers(program: BinaryProgram, z: np.ndarray, epsilon: float) -> np.ndarray:
    """Per penalty row, the multiplier that makes ``z``'s violation of it unprofitable.

    Rows ``z`` satisfies get 0. Equality rows are assumed to have unit coefficients (the
    repair argument counts variables); exclusions are repaired by dropping one of the two.
    """
    z = np.asarray(z, dtype=np.float64)
    m = program.marginal_objective(z)
    residual = program.residuals(z)[0]
    out = np.zeros(len(program.penalty_rows))
    for row in np.flatnonzero(np.abs(residual) > 0.5):
        members, _ = row_entries(program.eq_matrix, row)
        v = int(round(residual[row]))
        # The repair cost is what the violation saves: the cheapest repair of this row alone.
        if v > 0:  # surplus: drop the v members with the largest marginal objective
            on = np.sort(m[members[z[members] > 0.5]])[::-1]
            saved = -float(on[:v].sum())
        else:      # deficit: add the |v| missing members with the smallest marginal objective
            off = np.sort(m[members[z[members] < 0.5]])
            saved = float(off[: -v].sum())
        out[row] = max(saved, 0.0) / v**2 + epsilon
    r = len(program.eq_names)
    if len(program.exclusions):
        i, j = program.exclusions[:, 0], program.exclusions[:, 1]
        both = program.exclusion_products(z)[0] > 0.5
        saved = np.maximum(-np.maximum(m[i], m[j]), 0.0)  # drop the one that costs least
        out[r:] = np.where(both, saved + epsilon, 0.0)
    return out


class LagrangePostProcessor(PostProcessor):
    """Iterate: sample with ``λ = λ_b + λ'``; for every row violated by a near-optimal
    sample raise ``λ'_i`` to what makes the violation unprofitable (merged by maximum over
    the samples and the iterations); stop once the lowest-energy sample is feasible. The
    answer is the solve at ``λ_b + λ' + λ_margin``. Works with any solver that declares
    ``supports_multipliers``.

    Near-optimal samples are the ``near`` share of the distinct samples and, by default
    (``merge="undercut"``), every sample whose energy is below the best feasible one: each
    of those is a violation that still pays, and raising all of them at once saves the
    long tail of small steps. The solve before this post-processor is its first iteration
    (:meth:`first_solve`), so no solve is discarded; ``solver_calls`` counts every solve
    it used.
    """

    name = "lagrange"
    summary = "tune one penalty multiplier per row from samples, then re-solve"
    parameters = {
        "base": Float(0.5, low=0, doc="λ_b, the base multiplier that resolves the easy rows"),
        "margin": Float(0.0, low=0, doc="added to every row after tuning (the thesis' λ_off)"),
        "epsilon": Float(0.01, low=0, doc="ε of eq. 6.17"),
        "max_iter": Int(20, low=1, doc="iteration limit"),
        "near": Float(0.05, low=0, low_open=True, high=1,
                      doc="share of the distinct lowest-energy samples whose violations are merged"),
        "merge": Choice("undercut", ("undercut", "near"),
                        doc="whose violations raise λ': 'undercut' adds every sample below the "
                            "best feasible one to the 'near' share; 'near' is the share alone"),
        "start": Choice("zero", ("zero", "feasible"),
                        doc="λ' = 0, or the first-order multipliers of the problem's feasible point"),
    }

    @staticmethod
    def _start(program: BinaryProgram, base: float, epsilon: float, start: str) -> np.ndarray:
        """``λ'`` of the first iteration."""
        if start == "feasible":
            point = program.feasible_point
            if point is None:
                raise ValidationError("start", "is 'feasible' but the problem gives no feasible point",
                                      "use start='zero'")
            return np.maximum(program.first_order_multipliers(point, epsilon) - base, 0.0)
        return np.zeros(len(program.penalty_rows))

    @classmethod
    def first_solve(cls, program: BinaryProgram, params: dict[str, Any]) -> dict[str, Any]:
        if not program.penalty_rows or (params["start"] == "feasible"
                                        and program.feasible_point is None):
            return {}
        tuned = cls._start(program, params["base"], params["epsilon"], params["start"])
        return {"multipliers": (params["base"] + tuned).tolist()}

    def run(self, solution, resolve, *, base: float, margin: float, epsilon: float,
            max_iter: int, near: float, merge: str, start: str):
        if not resolve.supports_multipliers:
            raise ValidationError("solver", f"{resolve.name!r} takes no multipliers",
                                  "lagrange tunes penalty samplers such as neal or dwave")
        program = solution.program
        rows = len(program.penalty_rows)
        tuned = self._start(program, base, epsilon, start)
        calls_before = resolve.calls
        # The solve before us is our first iteration when it ran at our starting point.
        used = solution.result.info.get("multipliers")
        reused = used is not None and np.allclose(
            np.broadcast_to(np.asarray(used, dtype=float), tuned.shape), base + tuned)
        history, converged, result = [], False, None
        for iteration in range(1, max_iter + 1):
            lam = base + tuned
            result = solution.result if iteration == 1 and reused else resolve(multipliers=lam)
            ranked = result.aggregate()
            feasible_best = bool(ranked.feasible[0]) if ranked.num_samples else False
            history.append({"iteration": iteration, "max": float(lam.max(initial=0)),
                            "mean": float(lam.mean()) if rows else 0.0,
                            "best_feasible": feasible_best,
                            "feasible_fraction": ranked.feasible_fraction})
            if feasible_best:
                converged = True
                break
            count = max(1, int(np.ceil(near * ranked.num_samples)))
            if merge == "undercut" and ranked.feasible.any():  # all that undercut the best feasible
                count = max(count, int(np.argmax(ranked.feasible)))
            for z in ranked.samples[:count]:
                tuned = np.maximum(tuned, needed_multipliers(program, z, epsilon) - base)
        final = base + tuned + margin
        if not (converged and margin == 0):  # else the converged solve is already the answer
            result = resolve(multipliers=final)
        report = {"iterations": len(history), "converged": converged, "history": history,
                  "base": base, "margin": margin, "multipliers": final.tolist(),
                  "solver_calls": resolve.calls - calls_before + reused, "reused_first_solve": reused}
        return solution.with_extra(self.name, report, result=result)

    @classmethod
    def report(cls, extra: dict[str, Any], solution) -> dict[str, Any]:
        return {k: v for k, v in extra.items() if k != "history"} | {
            "max_multiplier": max(extra["multipliers"], default=0.0)}


@hookimpl
def register_postprocessors(register):
    register(LagrangePostProcessor)
