"""The benchmark runner: rows, gaps, plots, resumption after a kill, executors."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

import qvision
from qvision.bench import load_spec, read_rows, run_bench
from qvision.bench_report import annotate, write_reports

SPEC = """
output = "out/rows.jsonl"
x = "points"
[[problems]]
kind = "balanced-kmeans"
seeds = [0, 1]
grid = {{ points = [6, 8], clusters = [2] }}
[[solvers]]
name = "exhaustive"
[[solvers]]
name = "neal"
params = {{ num_reads = {reads}, seed = 0 }}
[[solvers]]
name = "balanced-kmeans"
params = {{ seed = 0 }}
"""


def write_spec(tmp_path, reads=30):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(reads=reads))
    return path


def test_every_pair_is_recorded_with_gaps_and_plots(tmp_path):
    spec = load_spec(write_spec(tmp_path))
    rows = run_bench(spec, workers=0, progress=False)
    assert len(rows) == len(spec.pairs()) == 12
    annotated = annotate(rows)
    for row in annotated:
        problem = qvision.problems.kmeans.BalancedKMeans.generate(seed=row["seed"], **row["instance_params"])
        exact = qvision.solve(problem, solver="exhaustive").objective
        assert row["best_known"] == pytest.approx(exact) and row["best_source"] == "exhaustive"
        assert row["gap_to_best"] == pytest.approx(max(row["objective"] - exact, 0) / exact)
    neal = [r for r in annotated if r["solver"] == "neal"]
    assert all(0 <= r["p_optimum"] <= 1 and r["num_reads"] == 30 for r in neal)
    report = write_reports(rows, spec.output, "points")
    assert report["paths"]["plot"].stat().st_size > 10_000
    assert "| neal | 6 |" in report["table"]


def test_errors_become_rows_not_crashes(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('[[problems]]\nkind = "balanced-kmeans"\ngrid = { points = [30], clusters = [2] }\n'
                    '[[solvers]]\nname = "exhaustive"\n')
    rows = run_bench(load_spec(path), workers=0, progress=False)
    assert rows[0]["status"] == "error" and "StateBudgetError" in rows[0]["error"]


def test_resume_skips_recorded_rows_and_drops_a_cut_line(tmp_path):
    spec = load_spec(write_spec(tmp_path))
    full = run_bench(spec, workers=0, progress=False)
    lines = spec.output.read_text().splitlines()
    spec.output.write_text("\n".join(lines[:5]) + "\n" + lines[5][:20])  # killed mid-write
    rows = run_bench(spec, workers=0, progress=False)
    keys = [(r["instance"], r["label"]) for r in read_rows(spec.output)]
    assert len(keys) == len(set(keys)) == len(full)
    assert read_rows(spec.output)[:5] == [json.loads(l) for l in lines[:5]]
    assert len(rows) == len(full)


def test_killed_run_restarts_with_every_row_exactly_once(tmp_path):
    spec_path = write_spec(tmp_path, reads=400)
    output = tmp_path / "out" / "rows.jsonl"
    command = [sys.executable, "-m", "qvision.cli", "bench", str(spec_path), "--workers", "1",
               "--no-plots"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and (not output.exists() or
                                      len(output.read_text().splitlines()) < 3):
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    before = len(read_rows(output))
    assert 3 <= before < 12, "the run should have been killed halfway"
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    keys = [(r["instance"], r["label"]) for r in read_rows(output)]
    assert len(keys) == 12 and len(set(keys)) == 12


def test_process_pool_and_dask_give_the_same_rows(tmp_path):
    pytest.importorskip("dask.distributed")
    spec = load_spec(write_spec(tmp_path))
    pooled = run_bench(spec, workers=2, progress=False)
    dask_spec = load_spec(write_spec(tmp_path), output=tmp_path / "dask.jsonl")
    dasked = run_bench(dask_spec, workers=1, scheduler="local", progress=False)

    def objectives(rows):
        return sorted((r["instance"], r["label"], round(r["objective"], 9)) for r in rows)

    assert objectives(pooled) == objectives(dasked)


@pytest.mark.parametrize("body, match", [
    ('[[problems]]\nkind = "balanced-kmeans"\n[[solvers]]\nname = "nope"\n', "unknown solver"),
    ('[[problems]]\nkind = "balanced-kmeans"\n[[solvers]]\nname = "neal"\nparams = { reads = 1 }\n',
     "reads"),
    ('[[problems]]\nkind = "nope"\n[[solvers]]\nname = "neal"\n', "problem kind"),
    ('output = 3\n[[solvers', "TOML"),
    ('[[solvers]]\nname = "neal"\n', "at least one"),
])
def test_bad_specs_are_clear_errors(tmp_path, body, match):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(qvision.QvisionError, match=match):
        load_spec(path)


def test_post_processors_run_inside_the_bench(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('[[problems]]\nkind = "balanced-kmeans"\nseeds = [0]\n'
                    'grid = { points = [9], clusters = [3] }\n'
                    '[[solvers]]\nname = "neal"\nparams = { num_reads = 200, seed = 0 }\n'
                    'post = ["lagrange", "boltzmann", "maxset"]\n'
                    'post_params = { lagrange = { base = 0.2 }, maxset = { p_min = 0.8 } }\n')
    row = run_bench(load_spec(path), workers=0, progress=False)[0]
    assert row["post"] == ["lagrange", "boltzmann", "maxset"]
    assert 0 < row["boltzmann_map_probability"] <= 1 and row["maxset_probability"] > 0.8
    assert row["maxset_reached"] is True and row["maxset_points"] >= 1
    assert row["lagrange_iterations"] >= 1 and row["lagrange_max_multiplier"] > 0
    # every scalar the solver reported is a column, without the bench naming it
    assert row["compile_time"] > 0 and "parameters" not in row


def test_a_second_run_on_the_same_rows_file_is_refused(tmp_path):
    from qvision.bench import _exclusive

    spec = load_spec(write_spec(tmp_path))
    spec.output.parent.mkdir(parents=True)
    with _exclusive(spec.output):
        with pytest.raises(qvision.QvisionError, match="another qvision bench"):
            run_bench(spec, workers=0, progress=False)
    assert len(run_bench(spec, workers=0, progress=False)) == 12
