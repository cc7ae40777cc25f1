"""A compiled program is a value: data only, no callback into the problem that made it.

Every family's program is pickled, solved in a fresh interpreter that imports nothing of
the family beyond what the registry loads (its plugin module), and checked against the
same solve in this process.
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import types

import numpy as np
import pytest

import qvision
from qvision.plugins_api.registry import get_problem_class

# kind -> (generator parameters of a small instance, solver, solver parameters)
INSTANCES = {
    "balanced-kmeans": ({"points": 9, "clusters": 3}, "exhaustive", {}),
    "frame-assignment-mot": ({"frames": 3, "detections": 2}, "exhaustive", {}),
    "frame-assignment-mot-exclusion": ({"frames": 3, "detections": 2}, "exhaustive", {}),
    "lane-assignment": ({"steps": 4}, "exhaustive", {}),
    "tracklet-assignment": ({"frames": 120}, "neal", {"num_reads": 20, "seed": 3}),
}

FRESH = r"""
import json, pickle, sys
import qvision
qvision.solvers()  # the registry loads every plugin and its solvers: that much is allowed
before = {name for name in sys.modules if name.startswith("qvision.problems")}
with open(sys.argv[1], "rb") as handle:
    program = pickle.load(handle)
solution = qvision.solve(program, solver=sys.argv[2], **json.loads(sys.argv[3]))
after = {name for name in sys.modules if name.startswith("qvision.problems")}
print(json.dumps({"objective": solution.objective, "sample": solution.result.samples[0].tolist(),
                  "imported": sorted(after - before)}))
"""


def callables_inside(value, seen=None) -> list[str]:
    """Paths of every function or bound method reachable through attributes and containers."""
    seen = set() if seen is None else seen
    if id(value) in seen or isinstance(value, (str, bytes, int, float, np.ndarray, np.generic)):
        return []
    seen.add(id(value))
    if isinstance(value, (types.FunctionType, types.MethodType)):
        return [getattr(value, "__qualname__", repr(value))]
    children = []
    if isinstance(value, dict):
        children = list(value.values())
    elif isinstance(value, (list, tuple, set)):
        children = list(value)
    elif hasattr(value, "__dict__") and not isinstance(value, type):
        children = list(vars(value).values())
    return [path for child in children for path in callables_inside(child, seen)]


def test_the_walk_finds_a_stored_callback():
    holder = types.SimpleNamespace(hint=[{"bound": lambda: 1.0}])
    assert [path.rsplit(".", 1)[-1] for path in callables_inside(holder)] == ["<lambda>"]


def test_every_family_with_a_generator_is_covered():
    kinds = {kind for kind in qvision.problem_kinds() if get_problem_class(kind).has_generator()}
    assert kinds == set(INSTANCES)


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(INSTANCES))
def test_a_compiled_program_pickles_and_solves_without_its_family(kind, tmp_path):
    params, solver, solver_params = INSTANCES[kind]
    problem = get_problem_class(kind).generate(seed=1, **params)
    program = problem.compile()
    assert callables_inside(program) == []
    path = tmp_path / "program.pickle"
    path.write_bytes(pickle.dumps(program))

    here = qvision.solve(program, solver=solver, **solver_params)
    done = subprocess.run([sys.executable, "-c", FRESH, str(path), solver, json.dumps(solver_params)],
                          capture_output=True, text=True, timeout=600, check=True)
    there = json.loads(done.stdout.splitlines()[-1])
    assert there["imported"] == []
    assert there["objective"] == pytest.approx(here.objective, rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(there["sample"], here.result.samples[0])
    assert program.is_feasible(np.asarray(there["sample"]))[0]
