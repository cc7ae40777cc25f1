"""Plugin registry: names, errors that list valid names, third-party registration."""

import importlib.metadata
import inspect

import numpy as np
import pytest

import qvision
from qvision import hookspecs
from qvision.problems import BalancedKMeans


@pytest.fixture
def problem():
    return BalancedKMeans(np.arange(8.0).reshape(4, 2), (2, 2))


def test_built_in_solvers_come_through_entry_points():
    assert {"exhaustive", "neal", "balanced-kmeans"} <= set(qvision.solvers())
    groups = {ep.name for ep in importlib.metadata.entry_points(group="qvision")}
    assert {"exhaustive", "neal", "balanced_kmeans", "problems"} <= groups
    assert "balanced-kmeans" in qvision.problem_kinds()
    assert {"lagrange", "boltzmann", "maxset"} <= set(qvision.postprocessors())


def test_unknown_solver_lists_valid_names(problem):
    with pytest.raises(qvision.UnknownSolverError) as error:
        qvision.solve(problem, solver="quantum-magic")
    assert isinstance(error.value, KeyError)
    for name in qvision.solvers():
        assert name in str(error.value)


def test_unknown_parameter_lists_valid_parameters(problem):
    with pytest.raises(qvision.UnknownParameterError) as error:
        qvision.solve(problem, solver="neal", num_read=10)
    message = str(error.value)
    assert "num_read" in message and "num_reads" in message and "num_sweeps" in message


def test_problem_solver_refuses_a_bare_program(problem):
    with pytest.raises(qvision.UnsupportedProblemError, match="BalancedKMeans"):
        qvision.solve(problem.compile(), solver="balanced-kmeans")


def test_every_hook_is_documented_and_implemented_by_a_built_in():
    manager = qvision.registry.plugin_manager()
    specs = [name for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
             if name.startswith("register_")]
    assert specs == ["register_postprocessors", "register_problems", "register_solvers"]
    for name in specs:
        assert getattr(hookspecs, name).__doc__.strip()
        assert list(inspect.signature(getattr(hookspecs, name)).parameters) == ["register"]
    implemented = {name for name in specs if getattr(manager.hook, name).get_hookimpls()}
    assert implemented == set(specs)


class GreedyZero(qvision.Solver):
    """A toy third-party solver: returns the all-zeros state."""

    name = "all-zeros"
    consumes = "program"
    summary = "test plugin"

    def run(self, program, problem=None, *, repeat: int = 1):
        return qvision.Result.from_samples(program, np.zeros((repeat, program.num_variables)))


class ThirdPartyPlugin:
    @qvision.hookimpl
    def register_solvers(self, register):
        register(GreedyZero)


def test_third_party_plugin_registers_and_unregisters(problem):
    plugin = ThirdPartyPlugin()
    qvision.register_plugin(plugin, name="third-party-test")
    try:
        assert "all-zeros" in qvision.solvers()
        sol = qvision.solve(problem, solver="all-zeros", repeat=2)
        assert sol.result.num_samples == 2 and not sol.feasible
        with pytest.raises(qvision.UnknownParameterError, match="repeat"):
            qvision.solve(problem, solver="all-zeros", times=2)
    finally:
        qvision.registry.unregister_plugin(plugin)
    assert "all-zeros" not in qvision.solvers()


def test_missing_dependency_is_reported_without_importing(monkeypatch, problem):
    class NeedsNothingInstalled(GreedyZero):
        name = "needs-missing"
        required_modules = ("qvision_surely_missing_module",)
        extra = "gurobi"

    ok, why = NeedsNothingInstalled.availability()
    assert not ok and "qvision[gurobi]" in why
    with pytest.raises(qvision.MissingDependencyError, match="pip install 'qvision\\[gurobi\\]'"):
        NeedsNothingInstalled.require()


def test_unknown_post_processor_and_misnamed_post_params(problem):
    with pytest.raises(qvision.UnknownNameError, match="post-processor"):
        qvision.solve(problem, post=["nope"])
    with pytest.raises(qvision.UnknownNameError, match="post_params"):
        qvision.solve(problem, post_params={"maxset": {"p_min": 0.9}})
