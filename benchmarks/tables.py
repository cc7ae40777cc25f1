"""Write the summaries of recorded benchmark runs into benchmarks/README.md.

Run after ``qvision bench benchmarks/solvers.toml`` and
``qvision bench benchmarks/regularisation.toml --workers 1``; nothing is re-run here.
"""

from __future__ import annotations

from pathlib import Path

from _report import machine, write_section
from qvision.bench import load_spec, read_rows
from qvision.bench_report import write_reports

HERE = Path(__file__).parent


def section(spec_name: str, how: str) -> None:
    spec = load_spec(HERE / spec_name)
    rows = read_rows(spec.output)
    if not rows:
        print(f"{spec_name}: no rows recorded yet; run it first")
        return
    report = write_reports(rows, spec.output, spec.x or "points")
    plot = report["paths"].get("plot")
    body = [f"Machine: {machine()}. {how}", "", report["table"]]
    if plot:
        body += ["", f"Plot: `{plot.relative_to(HERE)}` (not committed; regenerate with the command above)."]
    write_section(Path(spec_name).stem, "\n".join(body))
    print(report["table"])


if __name__ == "__main__":
    section("solvers.toml", "`qvision bench benchmarks/solvers.toml --workers 2` (two pairs at "
            "a time, so times include some contention).")
    section("regularisation.toml", "`qvision bench benchmarks/regularisation.toml --workers 1`.")
    section("regularisation_mot.toml",
            "`qvision bench benchmarks/regularisation_mot.toml --workers 1`.")
