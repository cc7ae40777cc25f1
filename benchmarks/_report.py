"""Shared helpers of the benchmark scripts: machine description and README sections."""

from __future__ import annotations

import os
import platform
import re
from pathlib import Path

README = Path(__file__).with_name("README.md")


def machine() -> str:
    """One line naming the CPU, core count, Python and the main library versions."""
    import dimod
    import numpy
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {numpy.__version__}, scipy {scipy.__version__}, dimod {dimod.__version__}")


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (benchmarks run headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def tracker_benchmark_arguments(description: str):
    """The command line the tracker benchmarks share: README section, fresh start, a subset
    of trackers by name, worker processes."""
    import argparse

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--write-readme", action="store_true")
    parser.add_argument("--fresh", action="store_true", help="ignore earlier results")
    parser.add_argument("--only", action="append", help="run only trackers whose name contains this")
    parser.add_argument("--workers", type=_workers, default=2, help="worker processes (0: in this one)")
    return parser


def _workers(text: str) -> int:
    """``--workers``: a whole number of processes, 0 or more (argparse's one-line error else)."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of worker processes (0 or more)")
    return value


def save_plot(fig, path: Path) -> None:
    """Lay out ``fig`` and write it (atomically) to ``path``, making its folder."""
    from qvision.files import save_figure

    fig.tight_layout()
    path.parent.mkdir(exist_ok=True)
    save_figure(fig, path, dpi=120)


def write_section(name: str, body: str) -> None:
    """Replace the README section between ``<!-- name:start -->`` and ``<!-- name:end -->``."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = README.read_text() if README.exists() else "# Benchmarks\n"
    block = f"{start}\n{body.rstrip()}\n{end}"
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    README.write_text(text)
