"""``qvision bench``: solver comparisons from a TOML spec, rows written as they finish.

:mod:`.spec` reads and checks a spec into pairs (an instance and a solver),
:mod:`.runner` solves the pairs in a pool with resume and a lock, and :mod:`.report`
summarises the rows into tables and plots. The CLI and the test kit sit on top of it; it
sits on top of the registry and :func:`qvision.solve`.
"""

from qvision.bench.report import (
           annotate,
           format_table,
           plot_summary,
           report_paths,
           summarise,
           write_reports,
)
from qvision.bench.runner import (
           append_row,
           current_rows,
           read_rows,
           run_bench,
           run_pair,
)
from qvision.bench.spec import BenchSpec, Pair, load_spec

__all__ = ["BenchSpec", "Pair", "load_spec", "run_pair", "run_bench", "read_rows", "append_row",
           "current_rows", "annotate", "summarise", "format_table", "plot_summary",
           "write_reports", "report_paths"]
