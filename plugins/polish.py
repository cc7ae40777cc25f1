"""``polish``: steepest descent from every sample, after any solver.

Each sample is walked downhill by single flips on the penalised BQM the solver sampled
(its reported multipliers; the default multipliers for solvers that take none) until no
flip lowers the energy (dwave-samplers ``SteepestDescentSolver``). The polished samples are
added to the originals, so the best feasible answer can only improve; the reads' counts
move to the polished samples (the starts keep count 0), so shares of reads stay shares of
the sampler's reads.
"""

from __future__ import annotations

import numpy as np

from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import PostProcessor


class PolishPostProcessor(PostProcessor):
    """Local minima by steepest descent from every returned sample."""

    name = "polish"
    summary = "steepest-descent polish of every sample (dwave-samplers SteepestDescentSolver)"
    required_modules = ("dwave.samplers",)
    parameters = {}

    def run(self, solution, resolve):
        from dwave.samplers import SteepestDescentSolver

        program, result = solution.program, solution.result
        multipliers = result.info.get("multipliers")
        bqm = program.to_bqm(multipliers)
        start = np.asarray(result.samples, dtype=np.int8)
        polished = SteepestDescentSolver().sample(bqm, initial_states=(start, program.variables))
        # One polished state per start, in the order of the starts.
        after = program.reorder(polished.record.sample, list(polished.variables)).astype(np.uint8)
        before_energy = program.energy(result.samples, multipliers)
        after_energy = program.energy(after, multipliers)
        # Each read's outcome is now its polished state, which carries the read's count; the
        # starts stay as samples (count 0), so a feasible start is never lost to a descent
        # into an infeasible minimum, and reads are not counted twice.
        descended = Result.from_samples(program, after, energies=after_energy,
                                        num_occurrences=result.num_occurrences)
        merged = Result.from_samples(program, result.samples, energies=before_energy,
                                     num_occurrences=np.zeros_like(result.num_occurrences)).extended(
            descended, info={**result.info, "polished": True})
        best = merged.best_index
        report = {"samples": int(result.num_samples),
                  "improved": int((after_energy < before_energy - 1e-9).sum()),
                  "energy_before": float(before_energy.min(initial=np.inf)),
                  "energy_after": float(after_energy.min(initial=np.inf)),
                  "objective_before": solution.objective,
                  "objective_after": None if best is None else float(merged.objectives[best])}
        return solution.with_extra(self.name, report, result=merged)


@hookimpl
def register_postprocessors(register):
    register(PolishPostProcessor)
