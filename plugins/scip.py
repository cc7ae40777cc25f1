"""``scip``: the constrained program in SCIP (pyscipopt), no size limit.

SCIP's objective must be linear, so the quadratic objective is carried one of two ways:

``epigraph`` (default)
    minimise ``t`` subject to ``t >= zᵀSz + lᵀz``, one quadratic constraint. The model stays
    as large as the objective, SCIP's nonlinear handlers see the quadratic form (and detect
    convexity, which is what ``regularisation`` provides), and it reformulates the binary
    products itself where that pays.
``linearised``
    one continuous ``y_ij`` per coupling with the exact binary product constraints
    (``y >= z_i + z_j − 1`` for a positive weight, ``y <= z_i``, ``y <= z_j`` for a
    negative one): a MILP. Regularisation has no effect here, since diagonal terms are
    linear on binaries.
"""

from __future__ import annotations

import numpy as np

from qvision.params import Choice
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.miqp import ConvexForm, MIQPOutcome, MIQPSolver
from qvision.program import BinaryProgram


def _rows(model, x, matrix, rhs, sense):
    from pyscipopt import quicksum

    if not matrix.shape[0]:
        return
    bounds = matrix.indptr[1:-1]  # every row's entries at once, not a call per row
    for r, (columns, values) in enumerate(zip(np.split(matrix.indices, bounds), np.split(matrix.data, bounds))):
        lhs = quicksum(float(a) * x[j] for j, a in zip(columns, values))
        model.addCons(lhs == float(rhs[r]) if sense == "==" else lhs <= float(rhs[r]))


# SCIP's parameter-group settings, as in its setSeparating / setHeuristics.
SETTINGS = ("default", "aggressive", "fast", "off")

# Many small programs, each with a warm start that is already a good incumbent (tracking windows).
# (measured: docs/guide/defaults.md)
WARM_STARTED_PARTS = {"formulation": "linearised", "separating": "off", "heuristics": "off"}
# Time windows of an assignment with a sparse objective (tracklets to robots): the MILP form
# closed them about twice as fast as the epigraph form; diagonal terms change nothing there.
ASSIGNMENT_WINDOWS = {"formulation": "linearised", "regularisation": "none"}


class ScipSolver(MIQPSolver):
    """SCIP on the constrained program."""

    name = "scip"
    summary = "SCIP MIQP/MILP on the constrained program, no size limit (pyscipopt)"
    required_modules = ("pyscipopt",)
    extra = "scip"
    profiles = {"warm-started-parts": WARM_STARTED_PARTS, "assignment-windows": ASSIGNMENT_WINDOWS}
    parameters = {**MIQPSolver.parameters,
                  "formulation": Choice("epigraph", ("epigraph", "linearised"),
                                        doc="how the quadratic objective is carried (module docstring)"),
                  "separating": Choice("default", SETTINGS,
                                       doc="SCIP's cutting-plane separators (setSeparating)"),
                  "heuristics": Choice("default", SETTINGS,
                                       doc="SCIP's primal heuristics (setHeuristics)")}
    status_map = {"optimal": "optimal", "timelimit": "time_limit", "infeasible": "infeasible",
                  "unbounded": "unbounded", "inforunbd": "infeasible_or_unbounded",
                  "gaplimit": "gap_limit", "userinterrupt": "interrupted", "nodelimit": "node_limit",
                  "sollimit": "solution_limit", "bestsollimit": "solution_limit"}

    def solve_form(self, program: BinaryProgram, form: ConvexForm, *, time_limit, mip_gap,
                   threads, seed, formulation, separating, heuristics) -> MIQPOutcome:
        from pyscipopt import SCIP_PARAMSETTING, Model

        model = Model()
        model.hideOutput()
        x = [model.addVar(vtype="B", name=f"z{j}") for j in range(program.num_variables)]
        _rows(model, x, program.eq_matrix, program.eq_rhs, "==")
        _rows(model, x, program.ineq_matrix, program.ineq_rhs, "<=")
        needed = program.exclusions_outside_implied()  # the rest lie inside implied cliques
        _rows(model, x, program.exclusion_matrix()[needed], np.ones(len(needed)), "<=")
        _rows(model, x, program.implied_matrix, program.implied_rhs, "<=")

        _objective(model, x, form, formulation)
        model.addObjoffset(form.offset)
        if program.warm_start is not None:  # partial: SCIP completes the auxiliary variables
            start = model.createPartialSol()
            for j, value in enumerate(program.warm_start.tolist()):
                model.setSolVal(start, x[j], value)
            model.addSol(start)

        if separating != "default":
            model.setSeparating(getattr(SCIP_PARAMSETTING, separating.upper()))
        if heuristics != "default":
            model.setHeuristics(getattr(SCIP_PARAMSETTING, heuristics.upper()))
        if time_limit is not None:
            model.setParam("limits/time", time_limit)
        model.setParam("limits/gap", mip_gap)
        if seed is not None:
            model.setParam("randomization/randomseedshift", seed)
        if threads is not None and threads > 1:
            model.setParam("parallel/maxnthreads", threads)
            model.solveConcurrent()
        else:
            model.optimize()

        solutions = [[model.getSolVal(sol, v) for v in x] for sol in model.getSols()]
        return MIQPOutcome(solutions, model.getStatus(), float(model.getDualbound()),
                           float(model.getSolvingTime()),
                           {"nodes": int(model.getNNodes()), "formulation": formulation})


def _objective(model, x: list, form: ConvexForm, formulation: str) -> None:
    """The convex form's objective on ``model``: as one epigraph row, or linearised with an
    auxiliary variable per coupling."""
    from pyscipopt import quicksum

    upper = form.quadratic.tocoo()
    off = upper.row < upper.col
    rows, cols, weights = upper.row[off], upper.col[off], 2.0 * upper.data[off]
    diag = form.quadratic.diagonal()
    if formulation == "epigraph":
        epigraph = model.addVar(lb=None, ub=None, name="objective")
        quadratic = quicksum(float(w) * x[i] * x[j] for i, j, w in zip(rows, cols, weights))
        quadratic += quicksum(float(d) * x[i] * x[i] for i, d in enumerate(diag) if d)
        linear = quicksum(float(b) * x[i] for i, b in enumerate(form.linear) if b)
        model.addCons(epigraph >= quadratic + linear)
        model.setObjective(epigraph, "minimize")
    else:
        terms = []
        for i, j, w in zip(rows.tolist(), cols.tolist(), weights.tolist()):
            y = model.addVar(lb=0.0, ub=1.0)
            if w > 0:
                model.addCons(y >= x[i] + x[j] - 1)
            else:
                model.addCons(y <= x[i])
                model.addCons(y <= x[j])
            terms.append(w * y)
        linear = form.linear + diag
        terms.extend(float(b) * x[i] for i, b in enumerate(linear) if b)
        model.setObjective(quicksum(terms), "minimize")


@hookimpl
def register_solvers(register):
    register(ScipSolver)
