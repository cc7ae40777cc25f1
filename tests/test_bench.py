"""The benchmark runner: rows, gaps, plots, resumption after a kill, executors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import qvision
from qvision.bench import annotate, load_spec, read_rows, run_bench, write_reports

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


def start_bench(tmp_path, reads: int, workers: int, **popen):
    """``qvision bench`` on the test spec in a process group of its own."""
    spec_path = write_spec(tmp_path, reads=reads)
    command = [sys.executable, "-m", "qvision.cli", "bench", str(spec_path), "--workers",
               str(workers), "--no-plots"]
    popen = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, **popen}
    process = subprocess.Popen(command, start_new_session=True, **popen)
    return process, tmp_path / "out" / "rows.jsonl", command, spec_path


@pytest.mark.slow
def test_killed_run_restarts_with_every_row_exactly_once(tmp_path):
    process, output, command, _ = start_bench(tmp_path, reads=400, workers=1)
    deadline = time.time() + 120
    while time.time() < deadline and process.poll() is None and (
            not output.exists() or len(output.read_text().splitlines()) < 3):
        time.sleep(0.05)
    assert process.poll() is None, f"the run ended (exit {process.returncode}) before it was killed"
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    before = len(read_rows(output))
    assert 3 <= before < 12, "the run should have been killed halfway"
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    keys = [(r["instance"], r["label"]) for r in read_rows(output)]
    assert len(keys) == 12 and len(set(keys)) == 12


@pytest.mark.slow
def test_process_pool_and_dask_give_the_same_rows(tmp_path):
    pytest.importorskip("dask.distributed")
    spec = load_spec(write_spec(tmp_path))
    pooled = run_bench(spec, workers=2, progress=False)
    dask_spec = load_spec(write_spec(tmp_path), output=tmp_path / "dask.jsonl")
    dasked = run_bench(dask_spec, workers=1, scheduler="local", progress=False)

    def objectives(rows):
        return sorted((r["instance"], r["label"], round(r["objective"], 9)) for r in rows)

    assert objectives(pooled) == objectives(dasked)


BASE = ('[[problems]]\nkind = "balanced-kmeans"\nseeds = [0]\ngrid = { points = [6], clusters = [2] }\n'
        '[[solvers]]\nname = "neal"\nparams = { num_reads = 5 }\n')


def test_the_base_of_the_bad_specs_is_good(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(BASE)
    assert len(load_spec(path).pairs()) == 1


@pytest.mark.parametrize("body, match", [
    ('[[problems]]\nkind = "balanced-kmeans"\n[[solvers]]\nname = "nope"\n', "unknown solver"),
    ('[[problems]]\nkind = "balanced-kmeans"\n[[solvers]]\nname = "neal"\nparams = { reads = 1 }\n',
     "reads"),
    ('[[problems]]\nkind = "nope"\n[[solvers]]\nname = "neal"\n', "problem kind"),
    ('output = 3\n[[solvers', "TOML"),
    ('[[solvers]]\nname = "neal"\n', "at least one"),
    ('seed = 1\n' + BASE, "unknown key 'seed'"),
    ('grids = 1\n' + BASE, "unknown key 'grids'.*did you mean"),
    (BASE.replace('name = "neal"', 'name = "neal"\nparms = { num_reads = 5 }'),
     "unknown key 'parms'; did you mean 'params'"),
    (BASE.replace("seeds = [0]", "seed = [0]"), "unknown key 'seed'; did you mean 'seeds'"),
    (BASE.replace("points = [6]", "points = []"), "grid.points: is \\[\\], not a non-empty list"),
    (BASE.replace("seeds = [0]", "seeds = []"), "seeds: is \\[\\]"),
    (BASE.replace("seeds = [0]", "seeds = [-1]"), "non-negative"),
    (BASE.replace("points = [6]", "point = [6]"), "axis 'point'.*did you mean 'points'"),
    ('x = "clusters2"\n' + BASE, "x: is 'clusters2', not a grid axis"),
    (BASE.replace('name = "neal"', 'name = "neal"\npost_params = { maxset = { p_min = 0.5 } }'),
     "post_params: names \\['maxset'\\], not in post"),
    (BASE.replace('num_reads = 5', 'num_reads = "many"'), "num_reads: is 'many'"),
    ('[[problems]]\nkind = "track-stitching"\n[[solvers]]\nname = "neal"\n', "no instance generator"),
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
                    '[[solvers]]\nname = "neal"\nparams = { num_reads = 5000, num_sweeps = 100, seed = 0 }\n'
                    'post = ["lagrange", "boltzmann", "maxset"]\n'
                    'post_params = { lagrange = { base = 0.2 }, maxset = { p_min = 0.8 } }\n')
    row = run_bench(load_spec(path), workers=0, progress=False)[0]
    assert row["post"] == ["lagrange", "boltzmann", "maxset"]
    assert 0 < row["boltzmann_map_probability"] <= 1 and row["maxset_probability"] > 0.8
    assert row["maxset_reached"] is True and row["maxset_points"] >= 1 and row["boltzmann_reliable"] is True
    assert row["lagrange_iterations"] >= 1 and row["lagrange_max_multiplier"] > 0
    # every scalar the solver reported is a column, without the bench naming it
    assert row["compile_time"] > 0 and "parameters" not in row


def test_a_second_run_on_the_same_rows_file_is_refused(tmp_path):
    from qvision.bench.runner import _exclusive

    spec = load_spec(write_spec(tmp_path))
    spec.output.parent.mkdir(parents=True)
    with _exclusive(spec.output):
        with pytest.raises(qvision.QvisionError, match="another qvision bench"):
            run_bench(spec, workers=0, progress=False)
    assert len(run_bench(spec, workers=0, progress=False)) == 12


def children_of(pid):
    """PIDs of the live processes whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def workers_of(pid):
    out = []
    for child in children_of(pid):
        try:
            if b"resource_tracker" not in Path(f"/proc/{child}/cmdline").read_bytes():
                out.append(child)
        except OSError:
            pass
    return out


def alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_for(condition, seconds):
    deadline = time.time() + seconds
    while time.time() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")


@pytest.mark.slow
@needs_proc
def test_sigkill_of_the_parent_takes_its_workers_and_a_restart_proceeds_at_once(tmp_path):
    process, output, command, _ = start_bench(tmp_path, reads=3000, workers=2)
    assert wait_for(lambda: output.exists() and len(output.read_text().splitlines()) >= 2, 120)
    workers = workers_of(process.pid)
    assert len(workers) == 2
    process.kill()  # the parent alone: the workers must follow it
    process.wait()
    assert wait_for(lambda: not any(alive(w) for w in workers), 5), "workers outlived the parent"
    before = {r["config"] for r in read_rows(output)}
    start = time.time()
    restart = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = restart.communicate(timeout=300)
    assert restart.returncode == 0, err
    assert "another qvision bench" not in err
    rows = read_rows(output)
    configs = [r["config"] for r in rows]
    assert len(configs) == len(set(configs)) == 12, "a row was lost or written twice"
    assert before <= set(configs)
    assert time.time() - start < 300


@pytest.mark.slow
@needs_proc
def test_sigkill_of_one_worker_costs_only_its_rows_which_the_next_run_redoes(tmp_path):
    process, output, command, spec_path = start_bench(
        tmp_path, reads=3000, workers=2, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: output.exists() and len(output.read_text().splitlines()) >= 1, 120)
    workers = workers_of(process.pid)
    assert workers
    os.kill(workers[0], signal.SIGKILL)  # as the OOM killer would
    out, err = process.communicate(timeout=300)
    assert process.returncode == 1, err
    assert "worker process died" in err and "again to retry" in err and "Traceback" not in err
    rows = read_rows(output)
    lost = [r for r in rows if r.get("error_kind") == "infrastructure"]
    assert 1 <= len(lost) <= 2  # only the jobs in flight
    assert len(rows) == 12
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    spec = load_spec(spec_path)
    from qvision.bench import current_rows

    current = current_rows(spec, read_rows(output))
    assert len(current) == 12 and all(r.get("error_kind") is None for r in current)
    assert {r["config"] for r in lost} <= {r["config"] for r in current}


def test_a_changed_parameter_reruns_its_pairs_and_stale_rows_are_not_reported(tmp_path):
    spec_path = write_spec(tmp_path, reads=30)
    first = run_bench(load_spec(spec_path), workers=0, progress=False)
    spec_path.write_text(SPEC.format(reads=40))
    second = run_bench(load_spec(spec_path), workers=0, progress=False)
    assert len(first) == len(second) == 12
    neal = [r for r in second if r["solver"] == "neal"]
    assert all(r["solver_params"]["num_reads"] == 40 and r["num_reads"] == 40 for r in neal)
    assert len(read_rows(spec_path.parent / "out" / "rows.jsonl")) == 16  # 4 neal rows reran


def test_bench_refuses_to_append_to_a_file_it_did_not_write(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    with pytest.raises(qvision.ValidationError, match="not a qvision bench rows file"):
        run_bench(load_spec(write_spec(tmp_path), output=notes), workers=0, progress=False)
    assert notes.read_text() == "my notes\n"


def test_a_corrupt_middle_line_is_quarantined_with_its_line_number(tmp_path):
    spec = load_spec(write_spec(tmp_path))
    run_bench(spec, workers=0, progress=False)
    lines = spec.output.read_text().splitlines()
    damaged = lines[:3] + ['{"instance": broken'] + lines[4:]
    spec.output.write_text("\n".join(damaged) + "\n")
    with pytest.warns(UserWarning, match="line 4 is not JSON"):
        rows = run_bench(spec, workers=0, progress=False)
    assert len(rows) == 12
    assert (spec.output.parent / "rows.jsonl.corrupt").read_text() == 'rows.jsonl:4: {"instance": broken\n'


def test_the_summary_keeps_every_varying_axis_apart(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('x = "points"\n[[problems]]\nkind = "balanced-kmeans"\nseeds = [0]\n'
                    'grid = { points = [6, 8], clusters = [2, 3] }\n'
                    '[[solvers]]\nname = "exhaustive"\n')
    spec = load_spec(path)
    rows = run_bench(spec, workers=0, progress=False)
    report = write_reports(rows, spec.output, "points", plots=False)
    assert len(report["summary"]) == 4
    assert {(s["points"], s["clusters"]) for s in report["summary"]} == {(6, 2), (6, 3), (8, 2), (8, 3)}
    assert "| solver | points | clusters |" in report["table"]


def test_time_to_target_is_the_fewest_reads_that_hit_with_99_percent():
    """TTS99 from its defining property: that many reads contain a hit with probability
    at least 0.99, one read fewer does not."""
    import math

    from qvision.bench.report import time_to_target

    for p, reads, seconds in ((0.1, 100, 2.0), (0.013, 1000, 5.0), (0.5, 10, 1.0)):
        row = {"status": "sampled", "wall_time": seconds, "num_reads": reads, "p_optimum": p}
        tts = time_to_target(row)
        needed = math.ceil(tts / (seconds / reads) - 1e-9)
        assert 1 - (1 - p) ** needed >= 0.99 > 1 - (1 - p) ** (needed - 1)
    assert time_to_target({"status": "sampled", "wall_time": 1.0, "num_reads": 10,
                           "p_optimum": 0.0}) == math.inf
    assert time_to_target({"status": "optimal", "wall_time": 3.0, "gap_to_best": 0.0}) == 3.0
    assert time_to_target({"status": "time_limit", "wall_time": 3.0, "gap_to_best": 0.2}) == math.inf
    assert time_to_target({"status": "error", "wall_time": None}) is None


def test_chain_statistics_get_columns_only_where_a_solver_reports_them():
    """Mean chain-break fraction per row group from the rows themselves, and no empty column
    in a table whose solvers have no chains."""
    from qvision.bench import format_table, summarise

    def row(label, seed, **facts):
        return {"label": label, "seed": seed, "instance_params": {"points": 30}, "status": "sampled",
                "wall_time": 1.0, "gap_to_best": 0.0, "feasible_fraction": 0.5, "tts99": 1.0, **facts}

    chained = [row("qpu", 0, chain_break_fraction=0.2, max_chain_length=7),
               row("qpu", 1, chain_break_fraction=0.5, max_chain_length=9), row("sa", 0)]
    summary = {s["label"]: s for s in summarise(chained, "points")}
    assert summary["qpu"]["chain_break_fraction"] == pytest.approx(0.35)
    assert summary["qpu"]["max_chain_length"] == pytest.approx(8.0)
    assert summary["sa"]["chain_break_fraction"] is None
    table = format_table(list(summary.values()), "points")
    assert table.splitlines()[0].endswith("| chain breaks | longest chain |")
    assert "| 0.35 | 8 |" in table and all(line.count("|") == table.splitlines()[0].count("|")
                                           for line in table.splitlines())
    assert "chain breaks" not in format_table(summarise([row("sa", 0)], "points"), "points")
