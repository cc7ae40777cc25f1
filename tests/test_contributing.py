"""CONTRIBUTING.md's examples, installed as a package with entry points, used as a user would.

The three example files and their entry points are taken from CONTRIBUTING.md as written,
laid out as an installed distribution (a package plus its ``.dist-info`` with
``entry_points.txt``, which is what ``pip install`` leaves), and driven through the CLI
in fresh processes: no core file knows them.
"""

import itertools
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

GUIDE = Path(__file__).resolve().parent.parent / "CONTRIBUTING.md"


def install(site: Path, name: str, files: dict[str, str], entry_points: dict[str, str]) -> None:
    """Lay out ``files`` and a dist-info whose entry points register them with qvision."""
    for relative, text in files.items():
        path = site / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        (path.parent / "__init__.py").touch()
    info = site / f"{name}-0.1.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    lines = "".join(f"{key} = {value}\n" for key, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[qvision]\n{lines}")


def guide_blocks() -> tuple[dict[str, str], dict[str, str]]:
    text = GUIDE.read_text()
    files = {}
    for block in re.findall(r"```python\n(.*?)```", text, flags=re.S):
        first = block.splitlines()[0]
        assert first.startswith("# file: "), "every Python block of the guide names its file"
        files[first.removeprefix("# file: ").strip()] = block
    tomls = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    entry_points = tomllib.loads(tomls[0])["project"]["entry-points"]["qvision"]
    return files, entry_points


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    files, entry_points = guide_blocks()
    assert set(files) == {"qv_example/solver.py", "qv_example/family.py", "qv_example/post.py"}
    install(site, "qv_example", files, entry_points)
    return site


def run(site: Path, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300,
                          env=env, cwd=cwd)


def brute_force(problem) -> float:
    n = len(problem.costs)
    return min(problem.cost_of(list(c)) for c in itertools.combinations(range(n), problem.k))


def test_the_example_plugins_register_and_list(site):
    done = run(site, "-m", "qvision.cli", "solvers", "--parameters")
    assert done.returncode == 0, done.stderr
    assert "random-states" in done.stdout and "num_reads = 100  (an integer >= 1)" in done.stdout
    done = run(site, "-m", "qvision.cli", "problems")
    assert "pick-k" in done.stdout and "PickK" in done.stdout
    assert "pick" in run(site, "-m", "qvision.cli", "--help").stdout
    assert "skipped" not in done.stdout + done.stderr


@pytest.mark.slow
def test_solve_with_the_new_solver_and_post_processor_from_the_shell(site, tmp_path):
    made = run(site, "-c", "from qv_example.family import PickK; "
               f"PickK.generate(seed=4, items=8, k=3).to_json({str(tmp_path / 'p.json')!r})")
    assert made.returncode == 0, made.stderr
    for solver, extra in [("exhaustive", ["--param", "num_samples=56"]),
                          ("random-states", ["--param", "num_reads=2000", "--param", "seed=1"])]:
        done = run(site, "-m", "qvision.cli", "solve", str(tmp_path / "p.json"), "--json", "--solver", solver,
                   *extra, "--post", "distinct", "--post-param", "distinct.top=3")
        assert done.returncode == 0, done.stderr
        out = json.loads(done.stdout)
        sys.path.insert(0, str(site))
        try:
            from qv_example.family import PickK
        finally:
            sys.path.remove(str(site))
        problem = PickK.generate(seed=4, items=8, k=3)
        assert len(out["answer"]) == 3
        assert out["objective"] == pytest.approx(problem.cost_of(out["answer"]))
        assert out["objective"] == pytest.approx(brute_force(problem))  # 56 answers: all found
        distinct = out["post"]["distinct"]
        assert len(distinct["best"]) == 3 and distinct["best"] == sorted(distinct["best"])
        if solver == "exhaustive":
            assert distinct["count"] == 56  # every feasible answer, C(8, 3)
        else:
            assert out["info"]["multipliers"] > 0  # the solve pipeline built the BQM


@pytest.mark.slow
def test_the_dispatcher_builds_the_bqm_with_the_requested_multipliers(site):
    script = (
        "import numpy as np, qvision\n"
        "from qv_example.family import PickK\n"
        "p = PickK.generate(seed=2, items=7, k=2)\n"
        "for lam in (0.0, 0.7, [2.5]):\n"
        "    sol = qvision.solve(p, 'random-states', num_reads=300, seed=3, multipliers=lam,\n"
        "                        post=['distinct'])\n"
        "    r = sol.result\n"
        "    assert np.allclose(r.energies, sol.program.energy(r.samples, lam)), lam\n"
        "    assert sol.distinct_count == len(np.unique(r.samples[r.feasible], axis=0))\n"
        "from qvision.testing import check_solver\n"
        "print(','.join(check_solver('exhaustive')))\n")
    done = run(site, "-c", script)
    assert done.returncode == 0, done.stderr
    assert "pick-k-6" in done.stdout and "unconstrained-qubo" in done.stdout


def test_the_new_cli_command_agrees_with_brute_force(site):
    done = run(site, "-m", "qvision.cli", "pick", "--items", "7", "--k", "3", "--seed", "5")
    assert done.returncode == 0, done.stderr
    sys.path.insert(0, str(site))
    try:
        from qv_example.family import PickK
    finally:
        sys.path.remove(str(site))
    objective = float(done.stdout.split("objective")[1])
    assert objective == pytest.approx(brute_force(PickK.generate(seed=5, items=7, k=3)), abs=1e-6)
    bad = run(site, "-m", "qvision.cli", "pick", "--k", "-1")
    assert bad.returncode == 2 and "integer >= 0" in bad.stderr and "Traceback" not in bad.stderr


def test_bench_runs_the_new_family_solver_and_post_processor(site, tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[[problems]]\nkind = "pick-k"\nseeds = [0, 1]\ngrid = { items = [6, 8] }\n'
                    '[[solvers]]\nname = "exhaustive"\n'
                    '[[solvers]]\nname = "random-states"\nparams = { num_reads = 50, seed = 0 }\n'
                    'post = ["distinct"]\n')
    done = run(site, "-m", "qvision.cli", "bench", str(spec), "--workers", "0", "--no-plots")
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in (tmp_path / "spec.jsonl").read_text().splitlines()]
    assert len(rows) == 8 and all(r["status"] != "error" for r in rows)
    for row in rows:
        if row["label"] == "random-states":
            assert row["distinct_count"] >= 1 and row["multipliers"] > 0
        else:
            assert row["status"] == "optimal" and row["num_feasible"] >= 15
    assert "| random-states | 6 |" in done.stdout


BROKEN = '''
import numpy as np
import qvision
from qvision.params import Int


class Misspelt:
    @qvision.hookimpl
    def register_solver(self, register):
        pass


class BadConsumes(qvision.Solver):
    name = "bad-consumes"
    consumes = "bqmm"

    def run(self, bqm):
        return None


class ReturnsNothing(qvision.Solver):
    name = "returns-nothing"
    consumes = "program"
    parameters = {"seed": Int(0, low=0)}

    def run(self, program, *, seed):
        return None


class Solvers:
    @qvision.hookimpl
    def register_solvers(self, register):
        register(BadConsumes)
        register(ReturnsNothing)


misspelt = Misspelt()
solvers = Solvers()
'''


@pytest.mark.slow
def test_broken_plugins_are_named_and_the_rest_keeps_working(tmp_path):
    site = tmp_path / "site"
    install(site, "qv_broken", {"qv_broken/plugins.py": BROKEN},
            {"misspelt": "qv_broken.plugins:misspelt", "solvers": "qv_broken.plugins:solvers"})
    problem = tmp_path / "p.json"
    assert run(site, "-c", "from qvision.problems.kmeans import generate_clusters; "
               f"generate_clusters((2, 2), seed=0).problem().to_json({str(problem)!r})").returncode == 0

    listed = run(site, "-m", "qvision.cli", "solvers")
    assert listed.returncode == 0 and "exhaustive" in listed.stdout
    text = listed.stdout + listed.stderr
    assert "'misspelt'" in text and "did you mean 'register_solvers'" in text
    assert "consumes is 'bqmm' (did you mean 'bqm'?)" in text and "Traceback" not in text

    rejected = run(site, "-m", "qvision.cli", "solve", str(problem), "--solver", "bad-consumes")
    assert rejected.returncode == 2 and "Traceback" not in rejected.stderr
    assert "'bad-consumes' was rejected: plugin 'solvers'" in rejected.stderr

    nothing = run(site, "-m", "qvision.cli", "solve", str(problem), "--solver", "returns-nothing")
    assert nothing.returncode == 2 and "Traceback" not in nothing.stderr
    assert "solver 'returns-nothing' (qv_broken.plugins) returned NoneType" in nothing.stderr

    fine = run(site, "-m", "qvision.cli", "solve", str(problem), "--solver", "exhaustive", "--json")
    assert fine.returncode == 0 and json.loads(fine.stdout)["feasible"]
    errors = [line for line in nothing.stderr.splitlines() if line.startswith("qvision: error")]
    assert len(errors) == 1
    assert np.all([not line.startswith(" ") for line in nothing.stderr.splitlines()])
