"""Every built-in solver through the qvision.testing conformance kit."""

import numpy as np
import pytest

import qvision
import qvision.params
from qvision.testing import check_solver, known_answer_problems

SOLVER_PARAMS = {
    "exhaustive": {},
    "neal": {"num_reads": 100, "seed": 0},
    "tabu": {"num_reads": 10, "seed": 0},
    "steepest-descent": {"num_reads": 300, "seed": 0},
    "sqa": {"num_reads": 300, "seed": 0},
    "openjij": {"num_reads": 100, "seed": 0},
    "feasible-anneal": {"num_reads": 20, "num_sweeps": 100, "seed": 0},
    "balanced-kmeans": {"n_init": 10, "seed": 0},
    "linear-assignment": {},
    "viterbi": {},
    "gurobi": {"seed": 0},
    "scip": {},
    "dwave": {"emulate": "pegasus", "seed": 0, "num_reads": 200},
}


SLOW = {"sqa", "dwave", "openjij", "tabu"}  # 3-16 s each here; the rest take under one


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW else name
                                  for name in sorted(SOLVER_PARAMS)])
def test_built_in_solver_conforms(name, tmp_path, monkeypatch):
    cls = qvision.get_solver(name)
    if not cls.is_available():
        pytest.skip(cls.availability()[1])
    monkeypatch.setenv("QVISION_CACHE_DIR", str(tmp_path))
    ran = check_solver(name, SOLVER_PARAMS[name])
    assert ran


def test_every_built_in_solver_is_covered():
    assert set(SOLVER_PARAMS) >= set(qvision.solvers())


def test_kit_optima_agree_with_the_exhaustive_solver():
    for case in known_answer_problems():
        assert qvision.solve(case.problem, solver="exhaustive").objective == pytest.approx(
            case.optimum)


def test_kit_catches_a_wrong_solver(registered_solver):
    class Wrong(qvision.Solver):
        name = "wrong-for-test"
        consumes = "program"
        parameters = {"seed": qvision.params.Int(0, low=0)}

        def run(self, program, *, seed):
            rng = np.random.default_rng(seed)
            return qvision.Result.from_samples(
                program, rng.integers(0, 2, size=(3, program.num_variables)))

    registered_solver(Wrong)
    with pytest.raises(AssertionError):
        check_solver("wrong-for-test")
