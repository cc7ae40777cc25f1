"""An input is used as given or refused, never quietly changed or ignored (issue 54): a
misspelt key of a problem file, an empty post-processor name, post-processor parameters
without the post-processor, penalty multipliers for a file that keeps its constraints, an
empty output path, a flag of the other kind of output, complex coordinates."""

import json

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.plugins_api.registry import get_problem_class
from qvision.problems.kmeans import BalancedKMeans

GENERATED = [kind for kind in qvision.problem_kinds() if get_problem_class(kind).has_generator()]


@pytest.fixture()
def problem_file(tmp_path):
    path = tmp_path / "p.json"
    BalancedKMeans(np.arange(8.0).reshape(4, 2), sizes=(2, 2)).to_json(path)
    return path


@pytest.mark.parametrize("kind", GENERATED)
def test_a_misspelt_key_of_every_familys_problem_file_is_refused_with_the_real_one(kind):
    problem = get_problem_class(kind).generate(seed=0)
    document = json.loads(problem.to_json())
    key = sorted(document["data"])[-1]
    document["data"][key[:-1] + key[-1] * 2] = document["data"][key]  # "sizes" -> "sizess"
    with pytest.raises(qvision.ValidationError, match=f"did you mean '{key}'"):
        qvision.load(json.dumps(document))
    assert type(qvision.load(problem.to_json())) is type(problem)  # the file as written still reads


@pytest.mark.parametrize("args, says", [
    (["--post", ","], "--post: is ','"), (["--post", "boltzmann,,maxset"], "empty name"),
    (["--post-param", "maxset.p_min=0.9"], "no --post was given")])
def test_post_processor_flags_that_say_nothing_are_refused(args, says, problem_file, capsys):
    assert main(["solve", str(problem_file), "--solver", "exhaustive", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and err.count("\n") == 0


@pytest.mark.parametrize("fmt", ["lp", "cqm"])
def test_multipliers_for_a_file_that_keeps_its_constraints_are_refused(fmt, problem_file, tmp_path, capsys):
    out = tmp_path / f"m.{fmt}"
    assert main(["export", str(problem_file), "--to", fmt, "--multipliers", "4", "--out", str(out)]) == 2
    assert "--multipliers" in capsys.readouterr().err and not out.exists()
    program = qvision.load(str(problem_file)).compile()
    with pytest.raises(qvision.ValidationError, match="multipliers"):
        qvision.write_program(program, out, multipliers=4.0)
    written, _ = qvision.write_program(program, tmp_path / "m.bqm", multipliers=4.0)  # a BQM takes them
    assert written.exists()


def test_an_empty_output_path_is_refused_not_replaced_by_a_default(problem_file, tmp_path, capsys):
    assert main(["export", str(problem_file), "--to", "lp", "--out", ""]) == 2
    assert "--out: is empty" in capsys.readouterr().err
    assert not problem_file.with_suffix(".lp").exists()


@pytest.mark.parametrize("args, flag", [
    (["--robots", "3"], "--robots"), (["--seconds", "5"], "--seconds"),
    (["--stream", "--repeats", "3"], "--repeats")])
def test_a_flag_of_the_other_kind_of_referee_output_is_refused(args, flag, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["referee", "generate", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"qvision: error: {flag}: applies to") and not out.exists()


def test_complex_coordinates_are_refused_not_cut_to_their_real_part():
    with pytest.raises(qvision.ValidationError, match="complex"):
        BalancedKMeans(np.array([[1 + 2j, 0], [0, 1], [3, 1], [4, 4]]), sizes=(2, 2))


def test_a_missing_extra_is_one_line_before_any_size_check_or_compile(monkeypatch, problem_file, capsys):
    """Without dwave-system the emulated QPU's size check would import it (a traceback of
    its own); the missing extra is named first, with the install that brings it."""
    dwave = qvision.get_solver("dwave")
    monkeypatch.setattr(dwave, "missing_module", classmethod(lambda cls: "dwave.system"))

    def never(*args, **kwargs):
        raise AssertionError("the size check ran before the extra was checked")

    monkeypatch.setattr(dwave, "check_size", classmethod(never))
    with pytest.raises(qvision.MissingDependencyError, match=r"qvision\[dwave\]"):
        qvision.solve(qvision.load(str(problem_file)), "dwave", emulate="pegasus")
    assert main(["solve", str(problem_file), "--solver", "dwave", "--param", "emulate=pegasus"]) == 2
    err = capsys.readouterr().err.strip()
    assert "qvision[dwave]" in err and err.count("\n") == 0


def test_a_progress_bar_writes_two_lines_to_a_log(tmp_path):
    """Where stderr is a file or a pipe (a log, CI), a bar is its first and last line only,
    however much work it counts (before: a line every 0.1 s, 16 KB on a long run)."""
    import re
    import subprocess
    import sys

    spec = tmp_path / "spec.toml"
    spec.write_text('output = "rows.jsonl"\n[[problems]]\nkind = "balanced-kmeans"\nseeds = [0, 1, 2, 3, 4, 5]\n'
                    'grid = { points = [8], clusters = [2] }\n[[solvers]]\nname = "exhaustive"\n')
    done = subprocess.run([sys.executable, "-m", "qvision.cli", "bench", str(spec), "--workers", "0"],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = [line for line in re.split(r"[\r\n]", done.stderr) if "bench:" in line and "%" in line]
    assert 1 <= len(lines) <= 2, lines
