"""How long a command takes before it does anything: interpreter start, imports, plugins.

Each command runs ``--repeat`` times in a fresh interpreter; the table gives the median
wall time beside the references measured in the same run: a bare ``python -c pass`` and
``import dimod, scipy.sparse`` (what the core used to import up front). Target (issue 23):
``qvision --help``, ``--version`` and ``solvers`` under 1 s here.

    python benchmarks/startup.py [--repeat 7] [--write-readme]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from _report import machine, write_section

COMMANDS = {
    "python -c pass (reference)": [sys.executable, "-c", "pass"],
    "import dimod, scipy.sparse (reference)": [sys.executable, "-c", "import dimod, scipy.sparse"],
    "python -c 'import qvision'": [sys.executable, "-c", "import qvision"],
    "qvision --version": [sys.executable, "-m", "qvision.cli", "--version"],
    "qvision --help": [sys.executable, "-m", "qvision.cli", "--help"],
    "qvision solvers": [sys.executable, "-m", "qvision.cli", "solvers"],
    "qvision track --help": [sys.executable, "-m", "qvision.cli", "track", "--help"],
}


def wall(command: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, capture_output=True, check=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args()
    for command in COMMANDS.values():  # warm the file cache, as a second run of a user's would be
        subprocess.run(command, capture_output=True, check=True)
    rows = [(name, wall(command, args.repeat)) for name, command in COMMANDS.items()]
    bare = rows[0][1]
    lines = ["| command | median wall (s) | × bare python |", "|---|---:|---:|"]
    lines += [f"| `{name}` | {seconds:.3f} | {seconds / bare:.1f} |" for name, seconds in rows]
    table = "\n".join(lines)
    print(table)
    if args.write_readme:
        write_section("startup", f"## Startup time (issue 23)\n\n`python benchmarks/startup.py "
                      f"--write-readme`, median of {args.repeat} runs each, on {machine()}.\n\n"
                      f"{table}\n\nThe core loads dimod and scipy on first use (`qvision.lazy`), "
                      "family `__init__` modules import their submodules on first use, and "
                      "plugin modules import their families' models inside the hooks that need "
                      "them; before this change `--help` took 3.1 s and `solvers` 3.0 s here.")


if __name__ == "__main__":
    main()
