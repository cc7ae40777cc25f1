"""Declared parameters: every built-in plugin's parameters refuse wrong types, values out of
range and wrong choices, from the API and from the command line, with one clear line."""

import json
import math

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.ocean.dimod_adapter import Passthrough
from qvision.params import (
    Choice,
    Float,
    Int,
    Multipliers,
    OneOf,
    Seq,
    parse_assignments,
)
from qvision.problems.kmeans import generate_clusters


def declared(kind):
    names = qvision.solvers() if kind == "solver" else qvision.postprocessors()
    get = qvision.get_solver if kind == "solver" else qvision.get_postprocessor
    return [(kind, name, key, param) for name in names
            for key, param in get(name).declared_parameters().items()]


# Parameters a wrapped dimod sampler checks itself (qvision.ocean.dimod_adapter.Passthrough) have no
# qvision rule to refuse values by; test_a_value_the_wrapped_sampler_refuses_is_one_line
# covers them.
EVERY = [entry for entry in declared("solver") + declared("post-processor")
         if not isinstance(entry[3], Passthrough)]


def as_text(value):
    """How a user would type ``value`` after ``--param key=``; None where no text exists."""
    if isinstance(value, str):
        return value
    try:
        return json.dumps(value)
    except TypeError:
        return None


@pytest.fixture(scope="module")
def problem():
    return generate_clusters((3, 3), seed=0).problem()


@pytest.fixture(scope="module")
def problem_file(tmp_path_factory, problem):
    path = tmp_path_factory.mktemp("p") / "p.json"
    problem.to_json(path)
    return str(path)


def _api(kind, name, key, value, problem):
    if kind == "solver":
        qvision.solve(problem, name, **{key: value})
    else:
        qvision.solve(problem, "exhaustive", post=[name], post_params={name: {key: value}})


def test_every_built_in_plugin_declares_documented_parameters():
    assert len(EVERY) >= 35
    for kind, name, key, param in EVERY:
        assert param.doc, f"{kind} {name!r} parameter {key} has no doc"
        assert param.check(param.default) == param.default or param.default is None


@pytest.mark.parametrize("kind, name, key, param", EVERY,
                         ids=[f"{n}.{k}" for _, n, k, _ in EVERY])
def test_invalid_values_are_one_line_errors_from_the_api(kind, name, key, param, problem):
    examples = param.invalid_examples()
    assert len(examples) >= 3
    for value in examples:
        with pytest.raises(qvision.ParameterError) as error:
            _api(kind, name, key, value, problem)
        message = str(error.value)
        assert f"{kind} {name!r} parameter {key}" in message and param.rule() in message
        assert "\n" not in message


@pytest.mark.parametrize("kind, name, key, param", EVERY,
                         ids=[f"{n}.{k}" for _, n, k, _ in EVERY])
def test_invalid_values_are_one_line_errors_from_the_command_line(kind, name, key, param,
                                                                  problem_file, capsys):
    texts = [t for t in map(as_text, param.invalid_examples()) if t is not None]
    assert texts
    for text in texts:
        if kind == "solver":
            argv = ["solve", problem_file, "--solver", name, "--param", f"{key}={text}"]
        else:
            argv = ["solve", problem_file, "--solver", "exhaustive", "--post", name,
                    "--post-param", f"{name}.{key}={text}"]
        assert main(argv) == 2, (argv, capsys.readouterr())
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and err.startswith("qvision: error:"), err
        assert f"parameter {key}" in err and param.rule() in err, err


@pytest.mark.parametrize("kind, name, key, param", EVERY,
                         ids=[f"{n}.{k}" for _, n, k, _ in EVERY])
def test_the_default_typed_on_the_command_line_reads_back_as_itself(kind, name, key, param):
    default = param.default
    text = "none" if default is None else "true" if default is True else (
        "false" if default is False else as_text(default))
    owner = qvision.get_solver(name) if kind == "solver" else qvision.get_postprocessor(name)
    assert parse_assignments([f"{key}={text}"], owner) == {key: default}


@pytest.mark.parametrize("call, match", [
    (dict(num_reads="abc"), "num_reads: is 'abc'; use an integer >= 1"),
    (dict(num_reads=0), "num_reads: is 0"),
    (dict(num_reads=-5), "num_reads: is -5"),
    (dict(num_reads=2.5), "num_reads: is 2.5"),
    (dict(num_reads=True), "num_reads: is True"),
    (dict(num_sweeps="many"), "num_sweeps: is 'many'"),
    (dict(beta_range=[1.0]), "beta_range: is \\[1.0\\]; use a list of 2 values"),
    (dict(seed=-1), "seed: is -1"),
])
def test_the_reported_neal_cases(call, match, problem):
    with pytest.raises(qvision.ParameterError, match=match):
        qvision.solve(problem, "neal", **call)


def test_the_reported_scip_case_and_a_choice_suggestion(problem):
    with pytest.raises(qvision.ParameterError, match="time_limit: is -1; use a finite number > 0"):
        qvision.solve(problem, "scip", time_limit=-1)
    with pytest.raises(qvision.ParameterError, match="did you mean 'linearised'"):
        qvision.solve(problem, "scip", formulation="linearized")


def test_values_are_converted_to_their_declared_type(problem):
    solution = qvision.solve(problem, "neal", num_reads=np.int64(20), seed=3.0,
                             beta_range=(np.float32(0.5), 4))
    assert solution.result.num_reads == 20
    assert Int(1).check(np.int32(7)) == 7 and isinstance(Int(1).check(7.0), int)
    assert Float(1.0).check(3) == 3.0 and isinstance(Float(1.0).check(3), float)
    assert Seq(Float(), length=2).check((1, 2)) == [1.0, 2.0]
    assert OneOf("a", Choice("a", ("a",)), Float(low=0)).parse("2") == 2.0
    np.testing.assert_array_equal(Multipliers().check([1, 2]), [1.0, 2.0])
    assert Multipliers().check({"row": 1}) == {"row": 1.0}
    assert math.isclose(Multipliers().parse("0.5"), 0.5)


def test_parameters_are_checked_before_anything_is_compiled():
    class Exploding(qvision.Problem):
        kind = "exploding-test"

        def compile(self):
            raise AssertionError("compiled before the parameters were checked")

        decode = to_dict = from_dict = lambda *a: None

    with pytest.raises(qvision.ParameterError):
        qvision.solve(Exploding(), "neal", num_reads=0)


def test_a_value_the_wrapped_sampler_refuses_is_one_line(problem, capsys, tmp_path):
    passed = [key for key, param in qvision.get_solver("tabu").declared_parameters().items()
              if isinstance(param, Passthrough)]
    assert "tenure" in passed
    with pytest.raises(qvision.ValidationError, match="TabuSampler refused") as error:
        qvision.solve(problem, "tabu", tenure="abc", num_reads=1, timeout=5)
    assert "\n" not in str(error.value)
    path = tmp_path / "p.json"
    problem.to_json(path)
    assert main(["solve", str(path), "--solver", "tabu", "--param", "tenure=abc"]) == 2
    err = capsys.readouterr().err
    assert "TabuSampler refused" in err and len(err.strip().splitlines()) == 1


def test_solver_parameters_are_checked_once_per_solve_however_many_multiplier_rounds(monkeypatch):
    """The one check of a solve's parameters is SolverCall.checked: the multiplier rounds,
    the schedule and the run take the call as it is (before the redesign of issue 53 they
    were checked three times, and again in every round)."""
    import qvision.params as params_module
    import qvision.solving.run as run_module

    checked = []
    real = params_module.check_given

    def counting(plugin, params, declared=None):
        checked.append((plugin.name, dict(params)))
        return real(plugin, params, declared)

    monkeypatch.setattr(params_module, "check_given", counting)
    monkeypatch.setattr(run_module, "check_given", counting)
    # Three variables that pay together: the first-order estimate (no single flip from the
    # feasible point pays) is far too small, so the multipliers rise over several rounds.
    quadratic = np.zeros((4, 4))
    quadratic[0, 1] = quadratic[1, 2] = quadratic[0, 2] = -10.0
    program = qvision.BinaryProgram(["a", "b", "c", "d"], quadratic, [0, 0, 0, 1.0],
                                    eq_matrix=[[1, 1, 1, 1]], eq_rhs=[1], feasible_point=[0, 0, 0, 1])
    solution = qvision.solve(program, "neal", num_reads=20, seed=1)
    assert solution.info["multiplier_rounds"] >= 2 and solution.feasible
    assert checked == [("neal", {"num_reads": 20, "seed": 1})]
    checked.clear()  # a post-processor's re-solve checks only what it changes
    with pytest.warns(UserWarning, match="unreliable"):  # 20 reads are few for a posterior
        qvision.solve(generate_clusters((3, 3), seed=0).problem(), "neal", num_reads=20, seed=1, post="boltzmann")
    assert checked[0] == ("neal", {"num_reads": 20, "seed": 1})
    assert all(name != "neal" or set(params) <= {"num_reads", "beta_range", "num_sweeps", "multipliers"}
               for name, params in checked[1:]), checked
