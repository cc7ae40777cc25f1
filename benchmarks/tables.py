"""Write the summaries of recorded benchmark runs into benchmarks/README.md.

Run after the ``qvision bench`` commands each section names; nothing is re-run here, and a
spec whose rows are missing is skipped.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from _report import machine, write_section

from qvision.bench import load_spec, read_rows, write_reports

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
        figure = HERE / "figures" / f"{Path(spec_name).stem}.png"
        shutil.copyfile(plot, figure)
        body += ["", f"![{Path(spec_name).stem}](figures/{figure.name})"]
    write_section(Path(spec_name).stem, "\n".join(body))
    print(report["table"])


if __name__ == "__main__":
    section("solvers.toml", "`qvision bench benchmarks/solvers.toml --workers 2` (two pairs at "
            "a time, so times include some contention).")
    section("samplers.toml", "`qvision bench benchmarks/samplers.toml --workers 2` (two pairs "
            "at a time, so times include some contention).")
    section("samplers_mot.toml", "`qvision bench benchmarks/samplers_mot.toml --workers 2`.")
    section("samplers_mot_exclusion.toml",
            "`qvision bench benchmarks/samplers_mot_exclusion.toml --workers 2`.")
    section("qpu.toml", "`qvision bench benchmarks/qpu.toml --workers 2`.")
    section("qpu_mot.toml", "`qvision bench benchmarks/qpu_mot.toml --workers 2`.")
    section("regularisation.toml", "`qvision bench benchmarks/regularisation.toml --workers 1`.")
    section("regularisation_mot.toml",
            "`qvision bench benchmarks/regularisation_mot.toml --workers 1`.")
