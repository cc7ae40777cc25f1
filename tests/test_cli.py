"""The command line, run as a user would run it."""

import json
import subprocess
import sys

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.params import parse_assignments
from qvision.problems.kmeans import generate_clusters


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "qvision.cli", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow
def test_solve_round_trip_equals_the_python_api(tmp_path):
    problem = generate_clusters((4, 4, 4), seed=8).problem()
    path = tmp_path / "problem.json"
    problem.to_json(path)
    for solver, params in [("exhaustive", []), ("neal", ["--param", "num_reads=200",
                                                         "--param", "seed=5"])]:
        done = run_cli("solve", str(path), "--solver", solver, "--json", *params)
        assert done.returncode == 0, done.stderr
        output = json.loads(done.stdout)
        api = qvision.solve(problem, solver=solver,
                            **({"num_reads": 200, "seed": 5} if params else {}))
        assert output["answer"]["labels"] == api.best.labels.tolist()
        assert output["objective"] == pytest.approx(api.objective)
        assert output["info"]["solver"] == solver


def test_solvers_lists_every_registered_solver():
    done = run_cli("solvers")
    assert done.returncode == 0
    for name in qvision.solvers():
        assert name in done.stdout
    assert "available" in done.stdout


def test_errors_are_messages_not_tracebacks(tmp_path, capsys):
    problem = generate_clusters((2, 2), seed=0).problem()
    path = tmp_path / "p.json"
    problem.to_json(path)
    assert main(["solve", str(path), "--solver", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown solver 'nope'" in err and "exhaustive" in err and "Traceback" not in err
    assert main(["solve", str(path), "--solver", "exhaustive", "--param", "bogus=1"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_param_text_is_converted_by_the_declared_type():
    dwave = qvision.get_solver("dwave")
    assert parse_assignments(["num_reads=1", "annealing_time=20", "emulate=pegasus",
                              "cache_embeddings=false", "chain_strength=2.5",
                              "embedding=[[0],[1]]", "seed=none"], dwave) == {
        "num_reads": 1, "annealing_time": 20.0, "emulate": "pegasus", "cache_embeddings": False,
        "chain_strength": 2.5, "embedding": [[0], [1]], "seed": None}
    neal = qvision.get_solver("neal")
    assert parse_assignments(["beta_range=0.1,5"], neal) == {"beta_range": [0.1, 5.0]}
    assert parse_assignments(["beta_range=[0.1, 5]"], neal) == {"beta_range": [0.1, 5.0]}
    with pytest.raises(qvision.ValidationError, match="--param"):
        parse_assignments(["novalue"], neal)
    with pytest.raises(qvision.ParameterError, match="num_reads.*an integer >= 1"):
        parse_assignments(["num_reads=abc"], neal)


def test_demo_agrees_with_an_independent_exact_solution():
    from qvision.problems.kmeans.demo import iris_subset, run_demo

    lines = []
    rows = run_demo(num_reads=100, echo=lines.append)
    points, species = iris_subset()
    assert len(points) == 15 and np.array_equal(np.bincount(species), [5, 5, 5])
    problem = qvision.problems.kmeans.BalancedKMeans(points, (5, 5, 5))
    assert rows["exhaustive"]["objective"] == pytest.approx(
        problem.objective_of(rows["exhaustive"]["labels"]))
    assert rows["neal"]["objective"] >= rows["exhaustive"]["objective"] - 1e-9
    assert any("126,126" in line for line in lines)


@pytest.mark.slow
def test_solve_with_post_processors_from_the_shell(tmp_path):
    problem = generate_clusters((3, 3, 3), seed=1).problem()
    path = tmp_path / "p.json"
    problem.to_json(path)
    done = run_cli("solve", str(path), "--solver", "exhaustive", "--json", "--param", "num_samples=300",
                   "--post", "boltzmann,maxset", "--post-param", "maxset.p_min=0.8")
    assert done.returncode == 0, done.stderr
    output = json.loads(done.stdout)
    api = qvision.solve(problem, solver="exhaustive", num_samples=300, post=["boltzmann", "maxset"],
                        post_params={"maxset": {"p_min": 0.8}})
    assert output["post"]["boltzmann"]["map_probability"] == pytest.approx(api.probability)
    assert output["post"]["maxset"]["probability"] == pytest.approx(api.maxset.probability)
    assert output["post"]["maxset"]["probability"] >= 0.8
    probabilities = [a["probability"] for a in output["post"]["boltzmann"]["alternatives"]]
    assert probabilities == sorted(probabilities, reverse=True)
