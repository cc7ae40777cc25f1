"""``gurobi``: the constrained program as an MIQP in Gurobi, with Hessian regularisation."""

from __future__ import annotations

import numpy as np

from qvision.errors import LicenceError
from qvision.hookspecs import hookimpl
from qvision.miqp import exclusion_rows, miqp_result, quadratic_variable_count, regularise
from qvision.program import BinaryProgram
from qvision.result import Result
from qvision.solver import Solver

# The licence that ships with gurobipy on PyPI.
PIP_LICENCE_QUADRATIC_LIMIT = 200
PIP_LICENCE_LINEAR_LIMIT = 2000
SIZE_LIMIT_EXCEEDED = 10010


def _status_name(code: int) -> str:
    from gurobipy import GRB

    names = {GRB.OPTIMAL: "optimal", GRB.TIME_LIMIT: "time_limit", GRB.INFEASIBLE: "infeasible",
             GRB.INF_OR_UNBD: "infeasible_or_unbounded", GRB.UNBOUNDED: "unbounded",
             GRB.INTERRUPTED: "interrupted", GRB.SUBOPTIMAL: "suboptimal",
             GRB.NODE_LIMIT: "node_limit", GRB.SOLUTION_LIMIT: "solution_limit"}
    return names.get(code, f"gurobi_status_{code}")


class GurobiSolver(Solver):
    """Gurobi on the constrained program: equality and inequality rows and exclusions are
    constraints, the objective stays quadratic (regularised as asked)."""

    name = "gurobi"
    consumes = "program"
    summary = "Gurobi MIQP on the constrained program (regularisation: none/seed/shift/qcr)"
    required_modules = ("gurobipy",)
    extra = "gurobi"

    def run(self, program: BinaryProgram, problem=None, *, time_limit: float | None = None,
            mip_gap: float = 1e-9, threads: int | None = None, seed: int | None = None,
            regularisation: str = "none") -> Result:
        """Solve to proven optimality or a limit.

        Parameters
        ----------
        time_limit : float, optional
            Seconds; the status is ``time_limit`` when it is reached.
        mip_gap : float
            Relative gap at which the solve stops.
        threads : int, optional
        seed : int, optional
        regularisation : {"none", "seed", "shift", "qcr"}
            See :mod:`qvision.miqp`.
        """
        import gurobipy as gp
        from gurobipy import GRB

        form = regularise(program, regularisation)
        env = gp.Env(empty=True)
        env.setParam("OutputFlag", 0)
        env.start()
        try:
            model = gp.Model(env=env)
            x = model.addMVar(program.num_variables, vtype=GRB.BINARY)
            model.setObjective(x @ form.quadratic @ x + form.linear @ x + form.offset, GRB.MINIMIZE)
            for matrix, sense, rhs in ((program.eq_matrix, "=", program.eq_rhs),
                                       (program.ineq_matrix, "<", program.ineq_rhs),
                                       (exclusion_rows(program), "<",
                                        np.ones(len(program.exclusions)))):
                if matrix.shape[0]:
                    model.addMConstr(matrix, x, sense, rhs)
            if time_limit is not None:
                model.Params.TimeLimit = float(time_limit)
            model.Params.MIPGap = float(mip_gap)
            if threads is not None:
                model.Params.Threads = int(threads)
            if seed is not None:
                model.Params.Seed = int(seed)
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
            return miqp_result(program, form, solutions, status=_status_name(model.Status),
                               bound=bound, runtime=float(model.Runtime), time_limit=time_limit,
                               nodes=int(model.NodeCount),
                               solver_gap=float(model.MIPGap) if model.SolCount else None)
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
