"""``lagrange``: per-row penalty multipliers tuned from samples (eq. 6.13–6.17, 7.3.5)."""

from __future__ import annotations

import numpy as np

from qvision.hookspecs import hookimpl
from qvision.lagrange import first_order_multipliers, needed_multipliers
from qvision.solver import PostProcessor


class LagrangePostProcessor(PostProcessor):
    """Iterate: sample with ``λ = λ_b + λ'``; for every row violated by a near-optimal
    sample raise ``λ'_i`` to what makes the violation unprofitable (merged by maximum over
    the samples and the iterations); stop once the lowest-energy sample is feasible. The
    final solve uses ``λ_b + λ' + λ_off``. Works with any solver that takes ``multipliers``.
    """

    name = "lagrange"
    summary = "tune one penalty multiplier per row from samples, then re-solve"

    def run(self, solution, solver, solver_params, *, base: float = 0.5, offset: float = 0.0,
            epsilon: float = 0.01, max_iter: int = 20, near: float = 0.05,
            start: str = "zero"):
        """Tune.

        Parameters
        ----------
        base : float
            ``λ_b``, the base value that resolves the easy rows.
        offset : float
            ``λ_off``, added after tuning to widen the spectral gap.
        epsilon : float
            ``ε`` of eq. 6.17.
        max_iter : int
            Iteration limit.
        near : float
            Share of the distinct lowest-energy samples whose violations are merged.
        start : {"zero", "feasible"}
            ``λ' = 0``, or the first-order multipliers of the problem's feasible point
            (thesis 7.3.5: a balanced k-means solution).
        """
        from dataclasses import replace

        from qvision.errors import ValidationError
        from qvision.registry import get_solver
        from qvision.solve import run_solver

        if "multipliers" not in get_solver(solver).parameters():
            raise ValidationError("solver", f"{solver!r} takes no multipliers",
                                  "lagrange tunes penalty samplers such as neal or dwave")
        program, problem = solution.program, solution.problem
        rows = len(program.penalty_rows)
        if start == "feasible":
            point = program.feasible_point()
            if point is None:
                raise ValidationError("start", "is 'feasible' but the problem gives no feasible point",
                                      "use start='zero'")
            tuned = np.maximum(first_order_multipliers(program, point, epsilon) - base, 0.0)
        elif start == "zero":
            tuned = np.zeros(rows)
        else:
            raise ValidationError("start", f"is {start!r}", "use 'zero' or 'feasible'")
        params = {k: v for k, v in solver_params.items() if k != "multipliers"}
        history, converged = [], False
        for iteration in range(1, max_iter + 1):
            lam = base + tuned
            result = run_solver(program, problem, solver, {**params, "multipliers": lam}).aggregate()
            feasible_best = bool(result.feasible[0]) if result.num_samples else False
            history.append({"iteration": iteration, "max": float(lam.max(initial=0)),
                            "mean": float(lam.mean()) if rows else 0.0,
                            "best_feasible": feasible_best,
                            "feasible_fraction": result.feasible_fraction})
            if feasible_best:
                converged = True
                break
            count = max(1, int(np.ceil(near * result.num_samples)))
            for z in result.samples[:count]:
                tuned = np.maximum(tuned, needed_multipliers(program, z, epsilon) - base)
        final = base + tuned + offset
        result = run_solver(program, problem, solver, {**params, "multipliers": final})
        result.info["lagrange"] = {"iterations": len(history), "converged": converged,
                                   "history": history, "base": base, "offset": offset,
                                   "multipliers": final.tolist()}
        return replace(solution, result=result, extras=dict(solution.extras))


@hookimpl
def register_postprocessors(register):
    register(LagrangePostProcessor)
