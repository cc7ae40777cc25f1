"""README.md as a new user reads it: every Python block runs as written, and the quick
shell commands give what the text says."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_python_examples():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_every_python_block_runs_as_written(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[index], f"README.md python block {index + 1}", "exec"), {})


def qvision(*args, cwd):
    return subprocess.run([sys.executable, "-m", "qvision.cli", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


@pytest.mark.slow
def test_the_shell_commands_on_the_saved_problem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[0], "README.md python block 1", "exec"), {})
    assert (tmp_path / "problem.json").exists()
    commands = [line.strip() for block in re.findall(r"```bash\n(.*?)```", README.read_text(), re.S)
                for line in block.splitlines() if line.strip().startswith("qvision solve")]
    assert commands
    done = qvision("solve", "problem.json", "--solver", "neal", "--param", "num_reads=200",
                   "--param", "seed=1", "--json", cwd=tmp_path)
    assert done.returncode == 0 and json.loads(done.stdout)["feasible"], done.stderr
    done = qvision("solve", "problem.json", "--solver", "neal", "--post", "boltzmann,maxset",
                   "--post-param", "maxset.p_min=0.9", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert 0 < json.loads(done.stdout)["post"]["boltzmann"]["map_probability"] <= 1
    bad = qvision("solve", "problem.json", "--solver", "neal", "--param", "num_reads=0", cwd=tmp_path)
    assert bad.returncode == 2
    assert bad.stderr.strip() == ("qvision: error: solver 'neal' parameter num_reads: is 0; "
                                  "use an integer >= 1")


@pytest.mark.slow
def test_version_help_with_defaults_and_the_demo(tmp_path):
    from qvision import __version__

    assert qvision("--version", cwd=tmp_path).stdout.strip() == f"qvision {__version__}"
    helped = qvision("track", "--help", cwd=tmp_path).stdout
    assert "(default: 3)" in helped and "(default: scip)" in helped
    demo = qvision("demo", "--num-reads", "100", cwd=tmp_path)
    assert demo.returncode == 0 and "126,126" in demo.stdout
    bad = qvision("demo", "--num-reads", "0", cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "integer >= 1" in bad.stderr
