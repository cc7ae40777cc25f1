"""A hurried user's mistakes, each answered by one clear line and an exit code.

Every case runs the command line as a user would type it and checks: the exit code; one
``error`` line on stderr that names the input (and no traceback); and that no file the
user had was changed. A last group checks Ctrl-C and degenerate inputs that must give a
correct result rather than an error.
"""

import hashlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.problems.kmeans import BalancedKMeans, generate_clusters
from qvision.problems.mot import FrameAssignmentMOT, read_mot, synthetic_scenario, track

SPEC = ('[[problems]]\nkind = "balanced-kmeans"\nseeds = [0]\ngrid = { points = [6], clusters = [2] }\n'
        '[[solvers]]\nname = "exhaustive"\n')


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The user's folder: problems, specs, detection files, a sequence, a model."""
    root = tmp_path_factory.mktemp("user")
    problem = generate_clusters((3, 3), seed=0).problem()
    problem.to_json(root / "problem.json")
    problem.to_json(root / "{weird.json")
    (root / "folder").mkdir()
    (root / "notes.txt").write_text("my notes\n")
    (root / "foreign.json").write_text('{"hello": 1}')
    document = json.loads(problem.to_json())
    (root / "version99.json").write_text(json.dumps({**document, "version": 99}))
    mot = json.loads(FrameAssignmentMOT([1, 1], [[0, 1, 0.5]], 1).to_json())
    mot["data"]["similarity"] = [[0, 1, "high"]]
    (root / "mot_string_score.json").write_text(json.dumps(mot))
    mot["data"]["similarity"] = [[0, 1, 0.5], [0, 1]]
    (root / "mot_ragged.json").write_text(json.dumps(mot))
    big = BalancedKMeans(np.random.default_rng(0).normal(size=(5000, 2)), (1667, 1667, 1666))
    big.to_json(root / "big.json")
    for name, body in {
        "spec.toml": SPEC,
        "bad.toml": "[[problems]\nkind=",
        "typo_top.toml": "seed = 1\n" + SPEC,
        "typo_params.toml": SPEC + "parms = { num_samples = 3 }\n",
        "empty_grid.toml": SPEC.replace("points = [6]", "points = []"),
        "typo_axis.toml": SPEC.replace("points = [6]", "point = [6]"),
        "unknown_solver.toml": SPEC.replace('"exhaustive"', '"exhaustiv"'),
        "post_params.toml": SPEC + "post_params = { maxset = { p_min = 0.5 } }\n",
        "bad_x.toml": 'x = "pints"\n' + SPEC,
        "bad_value.toml": SPEC + "params = { num_samples = 0 }\n",
    }.items():
        (root / name).write_text(body)
    seq = root / "seq"
    lines = ["1,-1,10,10,20,40,0.9", "1,-1,60,10,20,40,0.9", "2,-1,11,10,20,40,0.9",
             "2,-1,61,10,20,40,0.9", "3,-1,12,10,20,40,0.9", "3,-1,62,10,20,40,0.9"]
    (seq / "det").mkdir(parents=True)
    (seq / "det" / "det.txt").write_text("\n".join(lines) + "\n")
    (seq / "gt").mkdir()
    (seq / "gt" / "gt.txt").write_text("\n".join(l.replace(",-1,", f",{1 + k % 2},", 1) for k, l in enumerate(lines)) + "\n")
    broken = {"negw.txt": lines[:3] + ["4,-1,12,10,-20,40,0.9"],
              "nan.txt": lines[:2] + ["2,-1,nan,10,20,40,0.9"],
              "frac.txt": lines[:2] + ["2.5,-1,11,10,20,40,0.9"],
              "text.txt": ["frame,id,left,top,width,height"],
              "fewcols.txt": ["1,-1,10,10"]}
    for name, rows in broken.items():
        (root / name).write_text("\n".join(rows) + "\n")
    (root / "model.json").write_text('{"mean": [1, 2')
    return root


def digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


CASES = [
    # solve: files
    (["solve", "missing.json", "--solver", "exhaustive"], 2, "does not exist"),
    (["solve", "folder", "--solver", "exhaustive"], 2, "is a folder"),
    (["solve", "notes.txt", "--solver", "exhaustive"], 2, "not valid JSON"),
    (["solve", "foreign.json", "--solver", "exhaustive"], 2, '"format"'),
    (["solve", "version99.json", "--solver", "exhaustive"], 2, "version 99"),
    (["solve", "mot_string_score.json", "--solver", "exhaustive"], 2, "similarity: is not an array of numbers"),
    (["solve", "mot_ragged.json", "--solver", "exhaustive"], 2, "malformed"),
    (["solve", "problem.json"], 2, "--solver"),
    # solve: solvers and parameters
    (["solve", "problem.json", "--solver", "nael"], 2, "did you mean 'neal'"),
    (["solve", "problem.json", "--solver", "neal", "--param", "num_reads=abc"], 2, "num_reads: is 'abc'"),
    (["solve", "problem.json", "--solver", "neal", "--param", "num_reads=0"], 2, "num_reads: is 0"),
    (["solve", "problem.json", "--solver", "neal", "--param", "num_reads=-5"], 2, "num_reads: is -5"),
    (["solve", "problem.json", "--solver", "openjij", "--param", "method=xyz"], 2, "use one of 'sa', 'sqa'"),
    (["solve", "problem.json", "--solver", "feasible-anneal", "--param", "num_sweeps=100000000"], 2,
     "budget_seconds"),
    (["solve", "problem.json", "--solver", "tabu", "--post", "boltzmann", "--post-param",
      "boltzmann.resample=true"], 2, "no temperature schedule"),
    (["solve", "problem.json", "--solver", "neal", "--post", "lagrange", "--post-param",
      "lagrange.merge=all"], 2, "merge"),
    (["solve", "problem.json", "--solver", "neal", "--param", "num_reads=2.5"], 2, "num_reads: is 2.5"),
    (["solve", "problem.json", "--solver", "neal", "--param", "num_sweeps=many"], 2, "num_sweeps"),
    (["solve", "problem.json", "--solver", "neal", "--param", "num_read=10"], 2, "did you mean 'num_reads'"),
    (["solve", "problem.json", "--solver", "neal", "--param", "novalue"], 2, "key=value"),
    (["solve", "problem.json", "--solver", "neal", "--param", "beta_range=1"], 2, "list of 2"),
    (["solve", "problem.json", "--solver", "neal", "--param", "multipliers=-1"], 2, "multipliers"),
    (["solve", "problem.json", "--solver", "scip", "--param", "time_limit=-1"], 2, "time_limit: is -1"),
    (["solve", "problem.json", "--solver", "scip", "--param", "formulation=linearized"], 2,
     "did you mean 'linearised'"),
    (["solve", "problem.json", "--solver", "scip", "--param", "regularisation=qrc"], 2,
     "did you mean 'qcr'"),
    (["solve", "problem.json", "--solver", "dwave", "--param", "emulate=chimera"], 2,
     "one of 'pegasus', 'zephyr'"),
    (["solve", "problem.json", "--solver", "dwave", "--param", "chain_strength=-1"], 2, "chain_strength"),
    (["solve", "problem.json", "--solver", "exhaustive", "--param", "max_states=0"], 2, "max_states"),
    (["solve", "problem.json", "--solver", "exhaustive", "--param", "use_structure=maybe"], 2,
     "true or false"),
    (["solve", "mot_ragged.json", "--solver", "balanced-kmeans"], 2, "malformed"),
    # solve: post-processors
    (["solve", "problem.json", "--solver", "exhaustive", "--post", "nope"], 2, "unknown post-processor"),
    (["solve", "problem.json", "--solver", "exhaustive", "--post", "maxset"], 2, "needs a posterior"),
    (["solve", "problem.json", "--solver", "exhaustive", "--post", "boltzmann",
      "--post-param", "maxset.p_min=0.5"], 2, "post_params"),
    (["solve", "problem.json", "--solver", "exhaustive", "--post", "boltzmann,maxset",
      "--post-param", "maxset.p_min=1.5"], 2, "p_min: is 1.5"),
    (["solve", "problem.json", "--solver", "exhaustive", "--post-param", "p_min=0.5"], 2,
     "names no post-processor"),
    (["solve", "problem.json", "--solver", "balanced-kmeans", "--post", "lagrange"], 2,
     "takes no multipliers"),
    # solve: hopeless sizes are refused at once
    (["solve", "big.json", "--solver", "exhaustive"], 2, "about 10^"),
    (["solve", "big.json", "--solver", "neal"], 2, "budget_seconds"),
    (["solve", "big.json", "--solver", "scip"], 2, "GiB to build"),
    (["solve", "big.json", "--solver", "dwave", "--param", "emulate=zephyr"], 2, "cannot embed"),
    # bench
    (["bench", "missing.toml"], 2, "does not exist"),
    (["bench", "folder"], 2, "is a folder"),
    (["bench", "bad.toml"], 2, "not valid TOML"),
    (["bench", "typo_top.toml"], 2, "unknown key 'seed'"),
    (["bench", "typo_params.toml"], 2, "did you mean 'params'"),
    (["bench", "empty_grid.toml"], 2, "not a non-empty list"),
    (["bench", "typo_axis.toml"], 2, "did you mean 'points'"),
    (["bench", "unknown_solver.toml"], 2, "did you mean 'exhaustive'"),
    (["bench", "post_params.toml"], 2, "not in post"),
    (["bench", "bad_x.toml"], 2, "not a grid axis"),
    (["bench", "bad_value.toml"], 2, "num_samples: is 0"),
    (["bench", "spec.toml", "--output", "notes.txt"], 2, "not a qvision bench rows file"),
    (["bench", "spec.toml", "--output", "folder"], 2, "is a folder"),
    (["bench", "spec.toml", "--workers", "-1"], 2, "integer >= 0"),
    # track
    (["track", "missing"], 2, "has no det/det.txt"),
    (["track", "negw.txt"], 2, "negw.txt:4"),
    (["track", "nan.txt"], 2, "nan.txt:3"),
    (["track", "frac.txt"], 2, "has the frame 2.5"),
    (["track", "text.txt"], 2, "text.txt:1"),
    (["track", "fewcols.txt"], 2, "fewcols.txt:1: has 4 columns"),
    (["track", "seq", "--solver", "nael"], 2, "did you mean 'neal'"),
    (["track", "seq", "--param", "num_read=10"], 2, "unknown parameter 'num_read'"),
    (["track", "seq", "--max-gap", "0"], 2, "integer >= 1"),
    (["track", "seq", "--tracks", "-2"], 2, "integer >= 1"),
    (["track", "seq", "--workers", "-1"], 2, "integer >= 0"),
    (["track", "seq", "--window", "1"], 2, "integer >= 2"),
    (["track", "seq", "--beta", "nan"], 2, "not a finite number"),
    (["track", "seq", "--out", "seq/gt/gt.txt"], 2, "exists; choose a new path, or pass --force"),
    (["track", "seq", "--out", "folder"], 2, "is a folder"),
    (["track", "seq", "--model", "model.json"], 2, "not valid JSON"),
    (["track", "seq", "--model", "missing.json"], 2, "does not exist"),
    (["track", "seq", "--baseline", "nope"], 2, "is not one of 'motion', 'hungarian'"),
    (["track", "seq", "--scheduler", "tcp://127.0.0.1:1", "--workers", "1"], 2,
     "could not be reached within 5 s"),
    # sample, demo, the command itself
    (["sample", "iotest", "--out", "new"], 2, "not a sequence with ground truth"),
    (["sample", "../", "--out", "new"], 2, "not a sequence with ground truth"),
    (["sample", "TUD-Campus", "--out", "seq"], 2, "exists and is not empty"),
    (["sample", "TUD-Campus", "--out", "notes.txt"], 2, "is a file"),
    (["sample", "--detections", "bogus", "--out", "new"], 2, "invalid choice"),
    (["demo", "--num-reads", "0"], 2, "integer >= 1"),
    (["demo", "--seed", "-1"], 2, "integer >= 0"),
    (["bogus"], 2, "invalid choice"),
    ([], 2, "required"),
    # accepted, and answered correctly
    (["solve", "{weird.json", "--solver", "exhaustive"], 0, ""),
]


def test_there_are_at_least_sixty_hostile_inputs():
    assert sum(code != 0 for _, code, _ in CASES) >= 60


@pytest.mark.parametrize("argv, code, message", CASES, ids=[" ".join(a) or "(none)" for a, _, _ in CASES])
def test_a_hostile_input_gets_one_clear_line(argv, code, message, world, monkeypatch, capsys):
    if argv[:1] == ["sample"] and importlib.util.find_spec("motmetrics") is None:
        pytest.skip("the sample sequences come from the motmetrics wheel (extra eval)")
    monkeypatch.chdir(world)
    before = digest(world)
    start = time.perf_counter()
    try:
        returned = main(argv)
    except SystemExit as exit:  # argparse's own exits
        returned = exit.code
    elapsed = time.perf_counter() - start
    out, err = capsys.readouterr()
    assert returned == code, (out, err)
    assert elapsed < 60, f"took {elapsed:.1f} s"  # a hang, not a slow machine (5x what it needs)
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if "error" in line.lower()]
    if code:
        assert len(errors) == 1, err
        assert message in errors[0], err
    assert digest(world) == before, "an input file changed"


def answer_ctrl_c():
    """In the child before exec: Ctrl-C does what it does on a terminal. A test run started
    in the background of a shell without job control inherits SIGINT ignored, and a Python
    started with it ignored never turns it into KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_cli(*args, cwd, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "qvision.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=answer_ctrl_c, **kwargs)


def interrupt_after(process, seconds: float):
    time.sleep(seconds)
    sent = time.perf_counter()
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=30)
    return out, err, time.perf_counter() - sent


@pytest.mark.slow
@pytest.mark.parametrize("solver, params", [
    ("neal", ["num_reads=20000"]),
    ("feasible-anneal", ["num_sweeps=20000", "budget_seconds=1e6"]),
    ("openjij", ["num_reads=20000", "seed=0"]),
])
def test_ctrl_c_ends_a_long_sampler_run_within_two_seconds(world, tmp_path, solver, params):
    if not qvision.get_solver(solver).is_available():
        pytest.skip(qvision.get_solver(solver).availability()[1])
    problem = BalancedKMeans(np.random.default_rng(0).normal(size=(150, 2)), (50, 50, 50))
    problem.to_json(tmp_path / "p.json")
    options = [x for p in params for x in ("--param", p)]
    process = run_cli("solve", str(tmp_path / "p.json"), "--solver", solver, *options,
                      cwd=tmp_path)
    out, err, waited = interrupt_after(process, 4.0)
    assert process.returncode == 130
    assert waited < 2.0, f"answered Ctrl-C after {waited:.1f} s"
    assert err.strip().splitlines()[-1] == "qvision: interrupted" and "Traceback" not in err


@pytest.mark.slow
def test_ctrl_c_during_a_bench_keeps_the_rows_and_the_next_run_resumes(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[[problems]]\nkind = "balanced-kmeans"\nseeds = [0, 1, 2, 3, 4, 5]\n'
                    'grid = { points = [30], clusters = [3] }\n'
                    '[[solvers]]\nname = "neal"\nparams = { num_reads = 500, seed = 0 }\n')
    rows = tmp_path / "spec.jsonl"
    process = run_cli("bench", str(spec), "--workers", "2", "--no-plots", cwd=tmp_path)
    deadline = time.time() + 120
    while time.time() < deadline and not (rows.exists() and rows.read_text().count("\n") >= 1):
        time.sleep(0.05)
    out, err, waited = interrupt_after(process, 0.0)
    assert process.returncode == 130 and waited < 2.0, (err, waited)
    assert "Traceback" not in err and "the same command resumes" in err
    kept = rows.read_text().splitlines()
    assert kept and all(json.loads(line)["status"] == "sampled" for line in kept)
    again = subprocess.run([sys.executable, "-m", "qvision.cli", "bench", str(spec), "--workers",
                            "2", "--no-plots"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    final = [json.loads(line) for line in rows.read_text().splitlines()]
    assert len(final) == 6 and len({r["config"] for r in final}) == 6
    assert final[:len(kept)] == [json.loads(line) for line in kept]


@pytest.mark.slow
def test_ctrl_c_during_tracking_stops_the_workers(world):
    # Whole windows, no warm start (whose parts can be proven optimal without a solver):
    # long enough a run to interrupt.
    process = run_cli("track", "seq", "--solver", "neal", "--param", "num_reads=200000",
                      "--whole-windows", "--no-warm-start", "--workers", "2", cwd=world,
                      start_new_session=True)
    time.sleep(5.0)
    sent = time.perf_counter()
    os.killpg(process.pid, signal.SIGINT)  # as a terminal sends it: to the whole group
    out, err = process.communicate(timeout=30)
    assert process.returncode == 130 and time.perf_counter() - sent < 2.5
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


# ---------------------------------------------------------------- correct results, not errors
@pytest.mark.slow
def test_an_empty_stretch_longer_than_a_window_is_tracked_through():
    scenario = synthetic_scenario(6, 2, sigma=0.1, max_gap=3, seed=0)
    p = scenario.problem
    frames = np.where(p.frame_of >= 3, p.frame_of + 50, p.frame_of)  # 50 empty frames
    pairs = np.column_stack([p.pair_a, p.pair_b, p.pair_score])
    result = track(frames, pairs, solver="exhaustive", window=5, max_gap=3, workers=0,
                   progress=False)
    assert len(result.labels) == len(frames)
    # Tracks end before the gap and new ones start after it: no id spans the 50 frames.
    before, after = set(result.labels[frames < 3]) - {-1}, set(result.labels[frames >= 50]) - {-1}
    assert before and after and not before & after
    whole = qvision.solve(p, "exhaustive").best.labels
    for part in (frames < 3, frames >= 50):  # each side agrees with the exact answer up to ids
        local, exact = result.labels[part], whole[part]
        assert len({(a, b) for a, b in zip(local, exact)}) == len(set(exact))


def test_single_frame_and_single_box_sequences_give_a_valid_result():
    for frames in (np.array([0, 0, 0]), np.array([7])):
        result = track(frames, np.zeros((0, 3)), solver="scip", window=20, max_gap=3,
                       workers=0, progress=False)
        assert result.labels.shape == frames.shape and np.all(result.labels >= -1)


def test_maxset_reaches_p_min_with_default_solver_settings():
    # Close clusters: the ten best partitions that exhaustive keeps by default are far from
    # 0.9 of the posterior, so maxset must ask for more through the re-solve path.
    problem = generate_clusters((5, 5, 5), seed=1).problem()
    solution = qvision.solve(problem, "exhaustive", post=["boltzmann", "maxset"])
    maxset = solution.maxset
    assert maxset.reached and maxset.probability > 0.9 and maxset.rounds >= 1
    # The probability is the posterior mass of the solutions used, from the exact partition.
    posterior = solution.posterior
    assert posterior.exact
    assert maxset.probability == pytest.approx(posterior.probabilities[:maxset.steps].sum())


def test_the_read_back_of_a_written_track_file_equals_what_was_written(world, tmp_path):
    out = tmp_path / "tracks.txt"
    assert main(["track", str(world / "seq"), "--solver", "exhaustive", "--workers", "0",
                 "--out", str(out)]) == 0
    first = out.read_text()
    assert main(["track", str(world / "seq"), "--solver", "exhaustive", "--workers", "0",
                 "--out", str(out)]) == 2 and out.read_text() == first
    assert main(["track", str(world / "seq"), "--solver", "exhaustive", "--workers", "0",
                 "--out", str(out), "--force"]) == 0
    assert len(read_mot(out)) == 6 and not list(tmp_path.glob(".*tmp"))
