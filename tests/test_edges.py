"""The edges a careless or hurried user reaches: outputs that would destroy inputs, disks
that fail while writing, closed pipes, size knobs turned to absurd values, typed specs and
inputs that are subtly wrong. Each must be one clear line (or a correct result), never a
traceback, a hang, a silent wrong answer or a changed input file.
"""

import errno
import hashlib
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import qvision
from qvision.cli import main
from qvision.errors import OutputError, ValidationError
from qvision.files import Output, check_outputs, read_json, write_text_atomic
from qvision.problems.kmeans import BalancedKMeans, generate_clusters
from qvision.problems.mot import FrameAssignmentMOT

DETECTIONS = ["1,-1,10,10,20,40,0.9", "1,-1,60,10,20,40,0.9", "2,-1,11,10,20,40,0.9",
              "2,-1,61,10,20,40,0.9", "3,-1,12,10,20,40,0.9", "3,-1,62,10,20,40,0.9"]
SPEC = ('[[problems]]\nkind = "balanced-kmeans"\nseeds = [0]\ngrid = { points = [6], clusters = [2] }\n'
        '[[solvers]]\nname = "exhaustive"\n')


def digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and not p.is_symlink()}


@pytest.fixture()
def user(tmp_path, monkeypatch):
    """A user's folder: a sequence, a detection file, a problem, a spec, a robots game."""
    seq = tmp_path / "seq"
    (seq / "det").mkdir(parents=True)
    (seq / "det" / "det.txt").write_text("\n".join(DETECTIONS) + "\n")
    (seq / "gt").mkdir()
    (seq / "gt" / "gt.txt").write_text("\n".join(l.replace(",-1,", f",{1 + k % 2},", 1) for k, l in enumerate(DETECTIONS)) + "\n")
    (tmp_path / "det.txt").write_text("\n".join(DETECTIONS) + "\n")
    generate_clusters((3, 3), seed=0).problem().to_json(tmp_path / "problem.json")
    (tmp_path / "spec.toml").write_text(SPEC)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run(argv, capsys):
    """``main(argv)``: the exit code and stderr's lines."""
    try:
        code = main(argv)
    except SystemExit as exit:  # argparse's own exits
        code = exit.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return code, out, err


def one_error(err: str) -> str:
    lines = [line for line in err.splitlines() if "error" in line.lower()]
    assert len(lines) == 1, err
    return lines[0]


def assert_refused(argv, message, root: Path, capsys) -> None:
    """``argv`` exits 2 with one error line holding ``message``, and no file under ``root`` changed."""
    before = digest(root)
    code, _, err = run(argv, capsys)
    assert code == 2 and message in one_error(err), (code, err)
    assert digest(root) == before


# ------------------------------------------------------------------ outputs never destroy inputs
@pytest.mark.parametrize("argv, message", [
    (["track", "det.txt", "--solver", "exhaustive", "--out", "det.txt", "--force"], "is an input"),
    (["track", "seq", "--solver", "exhaustive", "--out", "seq/det/det.txt", "--force"], "is an input"),
    (["track", "seq", "--solver", "exhaustive", "--out", "seq/gt/gt.txt", "--force"], "is an input"),
    (["track", "seq", "--solver", "exhaustive", "--out", "same.png", "--plot", "same.png"], "also the path"),
    (["track", "seq", "--solver", "exhaustive", "--out", ""], "is empty"),
    (["track", "seq", "--solver", "exhaustive", "--plot", "p.txt"], "not a picture's"),
    (["track", "seq", "--solver", "exhaustive", "--out", "newfolder/"], "names a folder"),
    (["bench", "spec.toml", "--output", "newfolder/"], "names a folder"),
    (["bench", "spec.toml", "--output", ""], "is empty"),
    (["bench", "spec.toml", "--output", "spec.toml"], "is an input"),
])
def test_an_output_that_would_destroy_an_input_is_refused(argv, message, user, capsys):
    assert_refused(argv, message, user, capsys)
    assert not (user / "newfolder").exists() and not (user / "same.png").exists()


def test_robots_and_lanes_outputs_may_not_replace_their_inputs(user, capsys):
    assert main(["robots", "generate", "--out", "game", "--frames", "60", "--seed", "1"]) == 0
    assert main(["lanes", "generate", "--out", "lanes", "--trajectories", "2", "--steps", "20"]) == 0
    capsys.readouterr()
    for argv in (["robots", "solve", "game", "--solver", "exhaustive", "--out", "game/tracklets.csv", "--force"],
                 ["robots", "solve", "game", "--out", "game/log.json", "--force"],
                 ["lanes", "annotate", "lanes", "--out", "lanes/map.json", "--force"],
                 ["lanes", "annotate", "lanes", "--out", "lanes/trajectories.json", "--force"]):
        assert_refused(argv, "is an input", user, capsys)


def test_force_writes_through_a_symlink_and_refuses_a_fifo(user, capsys):
    target = user / "real.txt"
    target.write_text("old\n")
    (user / "link.txt").symlink_to(target)
    assert main(["track", "seq", "--solver", "exhaustive", "--workers", "0", "--out", "link.txt",
                 "--force"]) == 0
    assert (user / "link.txt").is_symlink() and len(target.read_text().splitlines()) == 6
    os.mkfifo(user / "pipe")
    code, _, err = run(["track", "seq", "--solver", "exhaustive", "--out", "pipe", "--force"], capsys)
    assert code == 2 and "not a regular file" in one_error(err)
    assert stat.S_ISFIFO(os.stat(user / "pipe").st_mode)


def test_written_files_respect_the_umask(user):
    previous = os.umask(0o022)
    try:
        write_text_atomic(user / "new.txt", "x")
        assert stat.S_IMODE(os.stat(user / "new.txt").st_mode) == 0o644
        os.chmod(user / "new.txt", 0o640)  # a replaced file keeps its own mode
        write_text_atomic(user / "new.txt", "y")
        assert stat.S_IMODE(os.stat(user / "new.txt").st_mode) == 0o640
    finally:
        os.umask(previous)


@pytest.mark.slow
def test_fresh_touches_nothing_until_the_run_starts_and_never_overwrites_a_backup(user, capsys):
    assert main(["bench", "spec.toml", "--workers", "0", "--no-plots"]) == 0
    rows = (user / "spec.jsonl").read_text()
    code, _, err = run(["bench", "spec.toml", "--fresh", "--scheduler", "tcp://127.0.0.1:1",
                        "--workers", "1"], capsys)
    assert code == 2 and (user / "spec.jsonl").read_text() == rows
    assert not list(user.glob("spec.jsonl.previous*"))
    for _ in range(2):
        assert main(["bench", "spec.toml", "--workers", "0", "--no-plots", "--fresh"]) == 0
    assert (user / "spec.jsonl.previous").read_text() == rows
    assert (user / "spec.jsonl.previous.2").exists()


# ------------------------------------------------------------------ write-time failures: one line
def test_a_read_only_or_full_disk_is_one_line_before_the_work(user, capsys, monkeypatch):
    import qvision.files as files

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(files.tempfile, "mkstemp", read_only)
    code, _, err = run(["track", "seq", "--solver", "exhaustive", "--out", "t.txt"], capsys)
    assert code == 4 and "read-only" in one_error(err) and "t.txt" in one_error(err)
    monkeypatch.undo()
    monkeypatch.chdir(user)
    monkeypatch.setattr(files.shutil, "disk_usage", lambda path: type("U", (), {"free": 1000})())
    code, _, err = run(["track", "seq", "--solver", "exhaustive", "--out", "t.txt"], capsys)
    assert code == 4 and "MiB free" in one_error(err)
    assert not (user / "t.txt").exists()


def test_a_failed_write_names_the_users_path_and_keeps_the_old_file(user, monkeypatch):
    path = user / "kept.txt"
    path.write_text("old")
    import qvision.files as files

    def full(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(OutputError, match="kept.txt.*disk is full") as caught:
        write_text_atomic(path, "new")
    assert ".tmp" not in str(caught.value)
    monkeypatch.undo()
    assert path.read_text() == "old" and not list(user.glob(".kept.txt.*"))


def test_a_closed_pipe_ends_quietly_and_an_ascii_terminal_gets_replacements(tmp_path):
    process = subprocess.Popen([sys.executable, "-m", "qvision.cli", "solvers", "--parameters"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    process.stdout.close()  # the reader (`| head -0`) is gone before anything is written
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) in (0, 141) and "Traceback" not in err, err
    ascii_run = subprocess.run([sys.executable, "-m", "qvision.cli", "solvers"], capture_output=True,
                               env={**os.environ, "PYTHONIOENCODING": "ascii"}, timeout=120)
    assert ascii_run.returncode == 0 and b"Traceback" not in ascii_run.stderr
    assert b"neal" in ascii_run.stdout


# ------------------------------------------------------------------ inputs that are subtly wrong
@pytest.fixture()
def bad_inputs(user):
    (user / "deep.json").write_text("[" * 200_000 + "]" * 200_000)
    (user / "bom.toml").write_bytes("\ufeff".encode() + SPEC.encode())
    (user / "nokind.json").write_text(json.dumps({"format": "qvision-problem", "version": 1, "data": {}}))
    (user / "-dash.json").write_text((user / "problem.json").read_text())
    os.mkfifo(user / "fifo.json")
    (user / "twice.txt").write_text("\n".join(DETECTIONS * 2) + "\n")
    (user / "far.txt").write_text("1,-1,10,10,20,40,0.9\n1000000000,-1,10,10,20,40,0.9\n")
    for name, body in {
        "params5.toml": SPEC + "params = 5\n",
        "output5.toml": "output = 5\n" + SPEC,
        "output_empty.toml": 'output = ""\n' + SPEC,
        "ten.toml": SPEC.replace("points = [6]", 'points = ["ten"]'),
        "frac.toml": SPEC.replace("points = [6]", "points = [6.5]"),
        "two_kinds.toml": 'x = "points"\n' + SPEC + '[[problems]]\nkind = "frame-assignment-mot"\n'
                          'grid = { frames = [3] }\n',
    }.items():
        (user / name).write_text(body)
    return user


@pytest.mark.parametrize("argv, message", [
    (["solve", "deep.json", "--solver", "exhaustive"], "nested too deeply"),
    (["solve", "nokind.json", "--solver", "exhaustive"], 'has no "kind"'),
    (["solve", "fifo.json", "--solver", "exhaustive"], "not a regular file"),
    (["solve", "/dev/null", "--solver", "exhaustive"], "not a regular file"),
    (["solve", "-dash.json", "--solver", "exhaustive"], "put -- before it"),
    (["solve", "problem.json", "--solver", "neal", "--param", "beta_range=[5,0.1]"], "increasing order"),
    (["solve", "problem.json", "--solver", "openjij", "--param", "method=sqa", "--param", "trotter=1000000"],
     "trotter"),
    (["solve", "problem.json", "--solver", "scip", "--param", "threads=100000"], "threads"),
    (["bench", "params5.toml"], "params: is 5"),
    (["bench", "output5.toml"], "output: is 5"),
    (["bench", "output_empty.toml"], "output: is empty"),
    (["bench", "ten.toml"], "takes points: int"),
    (["bench", "frac.toml"], "takes points: int"),
    (["bench", "two_kinds.toml"], "has no grid axis of"),
    (["track", "far.txt"], "spans 1,000,000,000 frames"),
    (["robots", "generate", "--out", "g", "--frames", "1000000000"], "above 200,000"),
    (["lanes", "generate", "--out", "l", "--blocks", "1000"], "above 50"),
    (["lanes", "generate", "--out", "l", "--trajectories", "10000000"], "above 100,000"),
    (["lanes", "generate", "--out", "l", "--trajectories", "100000", "--steps", "1000"], "samples"),
    (["lanes", "annotate", "--paths", "100000"], "above 1,000"),
])
def test_a_subtly_wrong_input_is_one_clear_line(argv, message, bad_inputs, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["qvision", *argv])  # the dash hint reads the real argv
    assert_refused(argv, message, bad_inputs, capsys)
    assert not (bad_inputs / "g").exists() and not (bad_inputs / "l").exists()


def test_a_spec_with_a_byte_order_mark_runs(bad_inputs, capsys):
    assert main(["bench", "bom.toml", "--workers", "0", "--no-plots"]) == 0


def test_repeated_detection_lines_are_dropped_with_a_warning(bad_inputs, capsys):
    code, out, err = run(["track", "twice.txt", "--solver", "exhaustive", "--workers", "0"], capsys)
    assert code == 0 and "repeat another line exactly" in err
    assert "2 tracks" in out  # two people, not four


def test_ground_truth_with_an_id_twice_in_a_frame_is_refused(user, capsys):
    lines = (user / "seq" / "gt" / "gt.txt").read_text().splitlines()
    lines.append(lines[0].replace(",10,10,", ",300,10,"))  # id 1 again in frame 1, elsewhere
    (user / "seq" / "gt" / "gt.txt").write_text("\n".join(lines) + "\n")
    code, _, err = run(["track", "seq", "--solver", "exhaustive", "--workers", "0"], capsys)
    assert code == 2 and "twice in frame 1" in one_error(err)


def test_a_lane_map_with_a_repeated_or_absurd_segment_is_refused(tmp_path):
    segment = {"id": "a", "polyline": [[0, 0], [10, 0]]}
    from qvision.problems.lanes import LaneMap

    with pytest.raises(ValidationError, match="segment id 'a' more than once"):
        LaneMap.from_dict({"segments": [segment, dict(segment, polyline=[[0, 5], [9, 5]])]})
    with pytest.raises(ValidationError, match="from the origin"):
        LaneMap.from_dict({"segments": [dict(segment, polyline=[[0, 0], [1e308, 0]])]})
    from qvision.problems.lanes import LaneAssignment

    lane_map = LaneMap.from_dict({"segments": [segment]})
    with pytest.raises(ValidationError, match=r"sample 1 is 1e\+308 m from the map's origin"):
        LaneAssignment(lane_map, [[1, 0], [1e308, 0], [2, 0]])


def test_json_that_is_not_utf8_is_one_line(tmp_path):
    (tmp_path / "log.json").write_bytes(b"\xff\xfe{}")
    with pytest.raises(ValidationError, match="not UTF-8"):
        read_json(tmp_path / "log.json", "log.json", "rewrite it")


@pytest.mark.parametrize("call, message", [
    (lambda: qvision.solve(None, "exhaustive"), "problem: is NoneType"),
    (lambda: qvision.solve(BalancedKMeans(np.eye(4), (2, 2)), "exhaustive", post_params=[1]),
     r"post_params: is \[1\]"),
    (lambda: FrameAssignmentMOT([1, 1], "0,1,0.5", 1), "similarity: is the string"),
    (lambda: FrameAssignmentMOT([1, 1], [[0, 1, 0.5]], 1, beta="x"), "beta: is 'x'"),
    (lambda: BalancedKMeans([], (2, 2)), "points: is empty"),
    (lambda: BalancedKMeans(np.full((4, 2), 1e300), (2, 2)), "overflow"),
    (lambda: qvision.solve(BalancedKMeans(np.random.default_rng(0).normal(size=(9000, 2)), (4500, 4500)),
                           "balanced-kmeans"), "an hour or more"),
])
def test_a_wrong_argument_in_python_is_a_validation_error(call, message):
    with pytest.raises(qvision.QvisionError, match=message):
        call()


@pytest.mark.slow
def test_a_long_trajectory_decodes_without_underflow():
    from qvision.problems.lanes import (
        action_probabilities,
        drive,
        path_posterior,
        urban_map,
    )
    from qvision.problems.lanes.model import LaneAssignment

    world = urban_map((2, 2))
    trajectory = drive(world, np.random.default_rng(0), steps=3000)
    problem = LaneAssignment(world.lane_map, trajectory.positions)
    posterior = path_posterior(problem, 5)
    # Zero out the probabilities, as they are on a trajectory ten times as long: the action
    # probabilities come from the paths' log probabilities, which do not underflow.
    underflowed = [(annotation, 0.0) for annotation, _ in posterior]
    probabilities, _ = action_probabilities(problem, posterior=underflowed)
    assert np.allclose(probabilities, action_probabilities(problem, posterior=posterior)[0])
    assert np.allclose(probabilities.sum(axis=1), 1.0)
    logs = np.array([a.log_probability for a, _ in posterior])
    assert np.all(np.diff(logs) <= 1e-9)  # best first


# ------------------------------------------------------------------ budgets and summaries
def test_workers_beyond_the_work_are_capped_with_a_line(user, capsys):
    code, _, err = run(["track", "seq", "--solver", "exhaustive", "--workers", "1000"], capsys)
    assert code == 0 and "1000 workers asked for" in err


def test_every_pair_failing_exits_non_zero_with_each_reason(user, capsys):
    (user / "hopeless.toml").write_text(SPEC.replace('name = "exhaustive"', 'name = "exhaustive"\n'
                                                     'params = { max_states = 1 }'))
    code, _, err = run(["bench", "hopeless.toml", "--workers", "0", "--no-plots"], capsys)
    assert code == 1 and "every one of the 1 pairs failed" in err and "1 pair failed: " in err


def test_summary_tables_stay_valid_with_a_pipe_in_a_label(user, capsys):
    (user / "pipe.toml").write_text(SPEC + 'label = "a|b"\n')
    assert main(["bench", "pipe.toml", "--workers", "0", "--no-plots"]) == 0
    table = [line for line in (user / "pipe.summary.md").read_text().splitlines() if line]
    cells = {len(line.replace("\\|", "").split("|")) for line in table}
    assert len(cells) == 1 and "a\\|b" in table[2]


def test_solve_prints_a_summary_and_json_on_request(user, capsys):
    code, out, _ = run(["solve", "problem.json", "--solver", "exhaustive"], capsys)
    assert code == 0 and out.startswith("exhaustive: best feasible objective") and "answer: " in out
    code, out, _ = run(["solve", "problem.json", "--solver", "exhaustive", "--json"], capsys)
    assert code == 0 and json.loads(out)["feasible"] is True


def test_family_help_shows_the_defaults(capsys):
    for argv in (["robots", "generate", "--help"], ["lanes", "annotate", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        assert "(default:" in capsys.readouterr().out


def test_robots_solve_and_lanes_annotate_draw_a_picture(user, capsys):
    assert main(["robots", "generate", "--out", "game", "--frames", "60", "--seed", "1"]) == 0
    assert main(["robots", "solve", "game", "--plot", "game.png"]) == 0
    assert main(["lanes", "generate", "--out", "lanes", "--trajectories", "3", "--steps", "30"]) == 0
    assert main(["lanes", "annotate", "lanes", "--solver", "neal", "--param", "num_reads=20",
                 "--paths", "0", "--plot", "lanes.jpg"]) == 0
    out = capsys.readouterr().out
    assert "solver neal" in out
    assert (user / "game.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (user / "lanes.jpg").read_bytes()[:2] == b"\xff\xd8"  # a JPEG, as its name says


def test_check_outputs_refuses_an_output_folder_holding_an_input(tmp_path):
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "data.txt").write_text("x")
    with pytest.raises(ValidationError, match="holds an input"):
        check_outputs([Output("--out", tmp_path / "in", folder=True)], inputs=[tmp_path / "in" / "data.txt"],
                      force=True)


@pytest.mark.slow
def test_ctrl_c_during_a_robots_solve_ends_within_seconds(tmp_path):
    import signal
    import time

    pytest.importorskip("pyscipopt")
    # A game SCIP needs about 20 s for here, interrupted well inside the solve (the model
    # is built within about 4 s).
    assert main(["robots", "generate", "--out", str(tmp_path / "game"), "--frames", "5000", "--seed", "3"]) == 0
    process = subprocess.Popen([sys.executable, "-m", "qvision.cli", "robots", "solve", str(tmp_path / "game")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(8.0)
    sent = time.perf_counter()
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    waited = time.perf_counter() - sent
    if "tracklets assigned" in out:  # a loaded machine: the solve was over before the signal
        pytest.skip("the solve finished before the interrupt")
    assert process.returncode == 130 and "Traceback" not in err, (process.returncode, out, err)
    assert waited < 5.0, f"answered Ctrl-C after {waited:.1f} s (needs about 1 s)"


def test_a_folder_written_halfway_leaves_nothing_behind(tmp_path):
    from qvision.files import staged_folder

    with pytest.raises(OSError):
        with staged_folder(tmp_path / "game") as stage:
            (stage / "game.json").write_text("{}")
            raise OSError(errno.ENOSPC, "No space left on device")  # the disk fills halfway
    assert list(tmp_path.iterdir()) == []  # no game folder, no hidden partial one
    (tmp_path / "game").mkdir()
    (tmp_path / "game" / "notes.txt").write_text("mine")
    (tmp_path / "game" / "game.json").write_text("old")
    with staged_folder(tmp_path / "game", force=True) as stage:  # --force into a folder that has files
        (stage / "game.json").write_text("new")
        (stage / "sub").mkdir()
        (stage / "sub" / "x.txt").write_text("x")
    assert (tmp_path / "game" / "game.json").read_text() == "new"
    assert (tmp_path / "game" / "notes.txt").read_text() == "mine"
    assert (tmp_path / "game" / "sub" / "x.txt").read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == ["game"]


@pytest.mark.slow
def test_a_dask_scheduler_without_workers_is_reached_not_a_type_error(user, capsys):
    pytest.importorskip("distributed")
    assert_refused(["track", "seq", "--solver", "exhaustive", "--scheduler", "tcp://127.0.0.1:1"],
                   "could not be reached", user, capsys)


def test_clip_still_drops_infinite_boxes(tmp_path):
    from qvision.problems.mot import read_mot

    (tmp_path / "det.txt").write_text("\n".join(DETECTIONS[:2] + ["2,-1,inf,10,20,40,0.9"]) + "\n")
    with pytest.warns(UserWarning, match="dropped 1 rows"):
        assert len(read_mot(tmp_path / "det.txt", clip=True)) == 2
    with pytest.raises(ValidationError, match="det.txt:3"):
        read_mot(tmp_path / "det.txt")


def test_a_staged_folder_keeps_another_writers_files_and_sweeps_killed_runs(tmp_path):
    from qvision.files import staged_folder

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    (tmp_path / f".game.{dead}.abc.partial").mkdir()  # a run killed with SIGKILL left this
    (tmp_path / f".game.{os.getpid()}.live.partial").mkdir()  # a live writer's
    with pytest.raises(OutputError, match="filled by something else") as caught:
        with staged_folder(tmp_path / "game") as stage:
            (stage / "game.json").write_text("mine")
            (tmp_path / "game").mkdir()  # another run creates and fills the folder meanwhile
            (tmp_path / "game" / "game.json").write_text("theirs")
    assert (tmp_path / "game" / "game.json").read_text() == "theirs"
    kept = [p for p in tmp_path.glob(".game.*.partial") if str(p) in str(caught.value)]
    assert len(kept) == 1 and (kept[0] / "game.json").read_text() == "mine"
    assert not (tmp_path / f".game.{dead}.abc.partial").exists()
    assert (tmp_path / f".game.{os.getpid()}.live.partial").exists()
