"""Plugin registry: names, errors that list valid names, contracts checked at registration."""

import importlib.metadata
import inspect
import pickle
import subprocess
import sys

import numpy as np
import pytest
from conftest import plugin_registering

import qvision
from qvision.params import Int
from qvision.plugins_api import hookspecs
from qvision.problems.kmeans import BalancedKMeans


@pytest.fixture
def problem():
    return BalancedKMeans(np.arange(8.0).reshape(4, 2), (2, 2))


def test_built_ins_come_through_entry_points_one_per_family():
    assert {"exhaustive", "neal", "balanced-kmeans"} <= set(qvision.solvers())
    groups = {ep.name: ep.value for ep in importlib.metadata.entry_points(group="qvision")}
    assert {"exhaustive", "neal", "kmeans", "mot"} <= set(groups)
    assert groups["kmeans"].startswith("qvision.problems.kmeans")
    assert {"balanced-kmeans", "frame-assignment-mot"} <= set(qvision.problem_kinds())
    assert {"lagrange", "boltzmann", "maxset"} <= set(qvision.postprocessors())
    assert qvision.plugins_api.registry.plugin_errors() == {}


def test_unknown_solver_lists_valid_names_and_the_closest(problem):
    with pytest.raises(qvision.UnknownSolverError) as error:
        qvision.solve(problem, solver="nael")
    assert isinstance(error.value, KeyError)
    assert "did you mean 'neal'" in str(error.value)
    for name in qvision.solvers():
        assert name in str(error.value)


def test_unknown_parameter_names_the_solver_and_the_closest(problem):
    with pytest.raises(qvision.UnknownParameterError) as error:
        qvision.solve(problem, solver="neal", num_read=10)
    message = str(error.value)
    assert "'num_read' of solver 'neal'" in message and "did you mean 'num_reads'" in message
    assert "num_sweeps" in message


def test_problem_solver_refuses_a_bare_program(problem):
    with pytest.raises(qvision.UnsupportedProblemError, match="balanced-kmeans problems only"):
        qvision.solve(problem.compile(), solver="balanced-kmeans")


def test_every_hook_is_documented_and_implemented_by_a_built_in():
    manager = qvision.plugins_api.registry.plugin_manager()
    specs = [name for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
             if name.startswith("register_")]
    assert specs == ["register_commands", "register_known_answers", "register_postprocessors",
                     "register_problems", "register_solvers"]
    for name in specs:
        assert getattr(hookspecs, name).__doc__.strip()
        assert len(inspect.signature(getattr(hookspecs, name)).parameters) == 1
    implemented = {name for name in specs if getattr(manager.hook, name).get_hookimpls()}
    assert implemented == set(specs)


class AllZeros(qvision.Solver):
    """A toy third-party solver: returns the all-zeros state ``repeat`` times."""

    name = "all-zeros"
    consumes = "program"
    summary = "test plugin"
    parameters = {"repeat": Int(1, low=1)}

    def run(self, program, *, repeat):
        return qvision.Result.from_samples(program, np.zeros((repeat, program.num_variables)))


def test_third_party_plugin_registers_and_unregisters(problem):
    plugin = plugin_registering(AllZeros)
    qvision.register_plugin(plugin, name="third-party-test")
    try:
        assert "all-zeros" in qvision.solvers()
        sol = qvision.solve(problem, solver="all-zeros", repeat=2)
        assert sol.result.num_samples == 2 and not sol.feasible
        with pytest.raises(qvision.UnknownParameterError, match="repeat"):
            qvision.solve(problem, solver="all-zeros", times=2)
        with pytest.raises(qvision.ParameterError, match="repeat.*an integer >= 1"):
            qvision.solve(problem, solver="all-zeros", repeat=0)
    finally:
        qvision.unregister_plugin(plugin)
    assert "all-zeros" not in qvision.solvers()


def _broken(**attributes):
    return type("Broken", (AllZeros,), {"name": "broken-test", **attributes})


@pytest.mark.parametrize("attributes, message", [
    ({"consumes": "bqmm"}, "consumes is 'bqmm' (did you mean 'bqm'?)"),
    ({"name": ""}, "has no name"),
    ({"parameters": {"repeat": 3}}, "not a qvision.params declaration"),
    ({"parameters": {"repeat": Int(0, low=1)}}, "default 0 of parameter 'repeat' breaks"),
    ({"parameters": {}}, "taken but not declared: ['repeat']"),
    ({"consumes": "problem"}, "declares no problem_types"),
])
def test_a_class_that_breaks_the_contract_is_refused_naming_the_plugin(attributes, message):
    plugin = plugin_registering(_broken(**attributes))
    with pytest.warns(UserWarning), pytest.raises(qvision.PluginError) as error:
        qvision.register_plugin(plugin, name="broken-plugin")
    assert message in str(error.value) and "broken-plugin" in str(error.value)
    assert "broken-test" not in qvision.solvers()


def test_registering_something_that_is_not_a_solver_class_is_refused():
    with pytest.warns(UserWarning), pytest.raises(qvision.PluginError, match="not a subclass"):
        qvision.register_plugin(plugin_registering(int), name="registers-int")


def test_a_misspelt_hook_is_refused_naming_the_plugin_and_the_right_hook():
    class Misspelt:
        @qvision.hookimpl
        def register_solver(self, register):  # the spec is register_solvers
            register(AllZeros)

    with pytest.raises(qvision.PluginError) as error:
        qvision.register_plugin(Misspelt(), name="misspelt-plugin")
    message = str(error.value)
    assert "misspelt-plugin" in message and "'register_solver'" in message
    assert "did you mean 'register_solvers'" in message
    assert qvision.plugins_api.registry.plugin_manager().get_plugin("misspelt-plugin") is None


def test_a_run_that_returns_none_is_a_plugin_error_naming_the_solver(problem):
    class ReturnsNothing(AllZeros):
        name = "returns-nothing"

        def run(self, program, *, repeat):
            return None

    plugin = plugin_registering(ReturnsNothing)
    qvision.register_plugin(plugin, name="returns-nothing-plugin")
    try:
        with pytest.raises(qvision.PluginError, match="'returns-nothing'.*returned NoneType"):
            qvision.solve(problem, solver="returns-nothing")
    finally:
        qvision.unregister_plugin(plugin)


def test_a_second_plugin_with_the_same_name_is_refused_and_the_first_kept(problem):
    clone = type("Clone", (AllZeros,), {"name": "exhaustive"})
    with pytest.warns(UserWarning), pytest.raises(qvision.PluginError, match="registered twice"):
        qvision.register_plugin(plugin_registering(clone), name="clone-plugin")
    assert qvision.get_solver("exhaustive").__name__ == "ExhaustiveSolver"


def test_missing_dependency_is_reported_without_importing():
    class NeedsNothingInstalled(AllZeros):
        name = "needs-missing"
        required_modules = ("qvision_surely_missing_module",)
        extra = "gurobi"

    ok, why = NeedsNothingInstalled.availability()
    assert not ok and "qvision[gurobi]" in why
    with pytest.raises(qvision.MissingDependencyError, match="pip install 'qvision\\[gurobi\\]'"):
        NeedsNothingInstalled.require()


def test_unknown_post_processor_and_misnamed_post_params(problem):
    with pytest.raises(qvision.UnknownNameError, match="post-processor"):
        qvision.solve(problem, "exhaustive", post=["nope"])
    with pytest.raises(qvision.UnknownNameError, match="post_params"):
        qvision.solve(problem, "exhaustive", post_params={"maxset": {"p_min": 0.9}})


@pytest.mark.parametrize("error", [
    qvision.ValidationError("points", "contain NaN", "remove them"),
    qvision.UnknownSolverError("nael", ["neal", "scip"]),
    qvision.UnknownParameterError("solver 'neal'", "num_read", ["num_reads"]),
    qvision.MissingDependencyError("solver 'x'", "gurobipy", "gurobi"),
    qvision.ParameterError("solver 'neal'", "num_reads", "abc", "an integer >= 1"),
    qvision.PluginError("plugin 'p': broken"),
])
def test_errors_pickle_with_their_message(error):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error)
    assert back.__dict__ == error.__dict__


def test_a_solve_resolves_its_parameters_once(monkeypatch):
    import qvision.plugins_api.solver as solver_module

    calls = []
    real = solver_module.resolve_parameters
    monkeypatch.setattr(solver_module, "resolve_parameters",
                        lambda cls, params: calls.append(cls.name) or real(cls, params))
    program = qvision.BinaryProgram(range(3), linear=[1.0, -1.0, 0.5])
    assert qvision.solve(program, solver="exhaustive").objective == pytest.approx(-1.0)
    assert calls == ["exhaustive"]


def test_every_declared_profile_passes_its_solvers_own_rules():
    declared = {name: qvision.get_solver(name).profiles for name in qvision.solvers()}
    assert "warm-started-parts" in declared["scip"] and "assignment-windows" in declared["scip"]
    for name, profiles in declared.items():
        cls = qvision.get_solver(name)
        for profile, params in profiles.items():
            resolved = cls.resolve_parameters(params)
            assert {k: resolved[k] for k in params} == params, (name, profile)
    scip = qvision.get_solver("scip")
    scip.profile("warm-started-parts")["formulation"] = "epigraph"  # a copy: the class keeps its own
    assert scip.profile("warm-started-parts")["formulation"] == "linearised"
    assert qvision.get_solver("neal").profile("warm-started-parts") == {}


def test_a_registry_loads_nothing_until_asked_and_a_fresh_one_keeps_what_a_test_adds(fresh_registry):
    from qvision.plugins_api.registry import Registry, current_registry, use_registry

    idle = Registry()
    assert idle._manager is None and not idle.load_errors  # nothing loaded yet
    assert sorted(idle.table("register_solvers")) == qvision.solvers()
    assert current_registry() is fresh_registry

    class Extra(qvision.Solver):
        name = "test-extra"
        consumes = "program"
        parameters = {}

        def run(self, program):
            return qvision.Result.from_samples(program, np.zeros((1, program.num_variables)))

    with use_registry() as inner:
        inner.register(plugin_registering(Extra))
        assert "test-extra" in qvision.solvers()
        assert qvision.solve(qvision.BinaryProgram(range(2)), solver="test-extra").objective == 0.0
    assert current_registry() is fresh_registry and "test-extra" not in qvision.solvers()


def test_listing_solvers_loads_neither_dimod_nor_scipy():
    # What solver.py promises: `qvision solvers` and --help never pay for a heavy library.
    code = ("import sys, qvision; qvision.solvers(); qvision.postprocessors(); "
            "print(sorted(m for m in ('dimod', 'scipy.sparse', 'pyscipopt', 'torch', 'sklearn') "
            "if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_a_lookup_by_name_loads_only_the_entry_point_of_that_name():
    """Before anything lists or hooks, ``get_solver("exhaustive")`` imports the exhaustive
    plugin alone and gives the class the full registry holds; a name no entry point carries
    loads them all, and a misspelt one still gets its suggestion."""
    code = ("import sys, qvision\n"
            "alone = qvision.get_solver('exhaustive'), qvision.get_postprocessor('boltzmann')\n"
            "loaded = sorted(m for m in sys.modules if m.startswith(('qvision.plugins.', 'qvision.problems.')))\n"
            "full = qvision.solvers() and (qvision.plugins_api.registry.current_registry().table('register_solvers')['exhaustive'],\n"
            "       qvision.plugins_api.registry.current_registry().table('register_postprocessors')['boltzmann'])\n"
            "print(loaded, alone == full)\n"
            "from qvision.plugins_api.registry import Registry, use_registry\n"
            "with use_registry(Registry()) as fresh:\n"
            "    cls = qvision.get_solver('balanced-kmeans')\n"
            "    print(cls.name, fresh._manager is not None)\n"
            "    try:\n"
            "        qvision.get_solver('exhaustiv')\n"
            "    except qvision.UnknownSolverError as error:\n"
            "        print('exhaustive' in str(error))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:3] == [
        "['qvision.plugins.boltzmann', 'qvision.plugins.exhaustive'] True", "balanced-kmeans True", "True"]


def test_a_plugin_whose_commands_fail_leaves_help_working_and_says_so_when_run(fresh_registry, capsys):
    """A plugin that clashes with another's flag (argparse raises) or breaks halfway: --help
    still works, a warning names it, and its half-added command is one line when run."""
    from qvision.cli import main

    class Broken:
        @qvision.hookimpl
        def register_commands(self, cli):
            half = cli.add_command("half-broken", lambda args: 0, help="added, then the plugin fails")
            half.add_argument("--x")
            half.add_argument("--x")  # argparse: conflicting option string

    fresh_registry.register(Broken(), "broken-commands")
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    out, err = capsys.readouterr()
    assert "half-broken" in out and "broken-commands" in err and "failed to add its commands" in err
    assert main(["half-broken"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("qvision: error:")]
    assert len(errors) == 1 and "broken-commands" in errors[0] and "reinstall or remove" in errors[0]
