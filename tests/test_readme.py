"""README.md and the manual's pages as a new user reads them: every Python block runs as
written, every command of the README runs, and the shell commands give what the text says."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
PAGES = [README, *sorted((ROOT / "docs").rglob("*.md"))]
PAGE_BLOCKS = [(page.relative_to(ROOT), k, block) for page in PAGES
               for k, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))]


def test_the_readme_is_a_quickstart_with_python_examples():
    assert len(README.read_text().splitlines()) <= 250
    assert BLOCKS and len(PAGE_BLOCKS) >= 8


@pytest.mark.parametrize("page, index, block", PAGE_BLOCKS, ids=[f"{p}-{k + 1}" for p, k, _ in PAGE_BLOCKS])
def test_every_python_block_runs_as_written(page, index, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(block, f"{page} python block {index + 1}", "exec"), {})


def readme_commands() -> list[str]:
    """Every ``qvision`` command of the README's shell blocks, comments cut off."""
    lines = [line.split("  #")[0].strip() for block in re.findall(r"```bash\n(.*?)```", README.read_text(), re.S)
             for line in block.splitlines()]
    return [line for line in lines if line.startswith("qvision ")]


@pytest.mark.slow
@pytest.mark.needs("pyscipopt", "trackeval", "motmetrics")
def test_every_command_of_the_readme_runs_as_written(tmp_path, monkeypatch):
    """In order, in one folder, as a new user would type them (the TOML block is the spec
    the bench command names; the first Python block writes problem.json)."""
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[0], "README.md python block 1", "exec"), {})
    (tmp_path / "spec.toml").write_text(re.findall(r"```toml\n(.*?)```", README.read_text(), re.S)[0])
    commands = readme_commands()
    assert {"demo", "solve", "bench", "sample", "track"} <= {c.split()[1] for c in commands}
    for command in commands:
        done = qvision(*command.split()[1:], cwd=tmp_path)
        assert done.returncode == 0 and "Traceback" not in done.stderr, (command, done.stderr[-2000:])
    assert (tmp_path / "tracks.txt").stat().st_size > 0 and (tmp_path / "results" / "tour.jsonl").exists()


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
