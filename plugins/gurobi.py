"""``gurobi``: the constrained program as an MIQP in Gurobi, with Hessian regularisation."""

from __future__ import annotations

import numpy as np

from qvision.errors import LicenceError, ValidationError
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.miqp import (
    ConvexForm,
    MIQPOutcome,
    MIQPSolver,
    quadratic_variable_count,
)
from qvision.program import BinaryProgram

# The licence that ships with gurobipy on PyPI.
PIP_LICENCE_QUADRATIC_LIMIT = 200
PIP_LICENCE_LINEAR_LIMIT = 2000
SIZE_LIMIT_EXCEEDED = 10010


class GurobiSolver(MIQPSolver):
    """Gurobi on the constrained program: equality and inequality rows and exclusions are
    constraints, the objective stays quadratic (regularised as asked)."""

    name = "gurobi"
    summary = "Gurobi MIQP on the constrained program (regularisation: none/seed/shift/qcr)"
    required_modules = ("gurobipy",)
    extra = "gurobi"
    # gurobipy.GRB status codes (documented constants, so the map needs no import).
    status_map = {2: "optimal", 3: "infeasible", 4: "infeasible_or_unbounded", 5: "unbounded",
                  8: "node_limit", 9: "time_limit", 10: "solution_limit", 11: "interrupted",
                  13: "suboptimal"}

    def solve_form(self, program: BinaryProgram, form: ConvexForm, *, time_limit, mip_gap,
                   threads, seed) -> MIQPOutcome:
        import gurobipy as gp
        from gurobipy import GRB

        env = gp.Env(empty=True)
        env.setParam("OutputFlag", 0)
        env.start()
        try:
            model = gp.Model(env=env)
            x = model.addMVar(program.num_variables, vtype=GRB.BINARY)
            needed = program.exclusions_outside_implied()  # the rest lie inside implied cliques
            model.setObjective(x @ form.quadratic @ x + form.linear @ x + form.offset, GRB.MINIMIZE)
            for matrix, sense, rhs in ((program.eq_matrix, "=", program.eq_rhs),
                                       (program.ineq_matrix, "<", program.ineq_rhs),
                                       (program.exclusion_matrix()[needed], "<",
                                        np.ones(len(needed))),
                                       (program.implied_matrix, "<", program.implied_rhs)):
                if matrix.shape[0]:
                    model.addMConstr(matrix, x, sense, rhs)
            if program.warm_start is not None:
                x.Start = program.warm_start
            if time_limit is not None:
                model.Params.TimeLimit = time_limit
            model.Params.MIPGap = mip_gap
            if threads is not None:
                try:
                    model.Params.Threads = threads
                except gp.GurobiError as error:  # above Gurobi's own range
                    raise ValidationError("threads", f"is {threads}; Gurobi refused it ({error})",
                                          "give at most the machine's cores, or leave it out") from None
            if seed is not None:
                model.Params.Seed = seed
            try:
                model.optimize()
            except gp.GurobiError as error:
                if error.errno == SIZE_LIMIT_EXCEEDED:
                    raise self._licence_error(program, form) from None
                raise
            solutions = []
            for k in range(model.SolCount):
                model.Params.SolutionNumber = k
                solutions.append(x.Xn)
            try:
                bound = float(model.ObjBound)
            except (gp.GurobiError, AttributeError):
                bound = None
            return MIQPOutcome(solutions, model.Status, bound, float(model.Runtime),
                               {"nodes": int(model.NodeCount),
                                "reported_mip_gap": float(model.MIPGap) if model.SolCount else None})
        finally:
            env.dispose()

    @staticmethod
    def _licence_error(program: BinaryProgram, form) -> LicenceError:
        quadratic = quadratic_variable_count(form)
        return LicenceError(
            f"gurobi: the size-limited licence that ships with gurobipy on PyPI allows models "
            f"with quadratic terms up to {PIP_LICENCE_QUADRATIC_LIMIT} variables (linear models up "
            f"to {PIP_LICENCE_LINEAR_LIMIT}); this model has {quadratic} variables in quadratic "
            f"terms ({program.num_variables} in all). Use solver='scip' (no size limit), or "
            "install a full Gurobi licence (gurobi.lic / GRB_LICENSE_FILE).")


@hookimpl
def register_solvers(register):
    register(GurobiSolver)
