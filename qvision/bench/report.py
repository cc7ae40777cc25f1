"""Turning benchmark rows into gaps, a summary table and plots."""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from qvision.files import save_figure, write_atomic, write_text_atomic

__all__ = ["annotate", "summarise", "format_table", "plot_summary", "write_reports", "report_paths"]

SOLVED_GAP = 1e-7


def annotate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each row with ``best_known`` (a proven optimum — a row whose status is ``optimal`` —
    where any solver gave one, else the best over all solvers), ``best_source`` (the label
    that gave it), ``gap_to_best`` and ``p_optimum``: for samplers (status ``sampled``) the
    share of reads that hit the best known objective; ``None`` for solvers whose samples
    are not reads (exact and MIQP solvers)."""
    by_instance = defaultdict(list)
    for row in rows:
        by_instance[row["instance"]].append(row)
    out = []
    for instance_rows in by_instance.values():
        found = [r for r in instance_rows if r.get("objective") is not None]
        proven = [r for r in found if r.get("status") == "optimal"]
        if proven:
            reference = min(proven, key=lambda r: r["objective"])
            best, source = reference["objective"], reference["label"]
        elif found:
            best, source = min(r["objective"] for r in found), "best of solvers"
        else:
            best, source = None, None
        for row in instance_rows:
            row = dict(row, best_known=best, best_source=source)
            objective = row.get("objective")
            if objective is None or best is None:
                row.update(gap_to_best=None, p_optimum=0.0 if row.get("status") == "sampled" else None)
            else:
                gap = max(objective - best, 0.0) / max(abs(best), 1e-12)
                share = row.get("reads_at_best", 0) / max(row.get("num_reads", 1), 1)
                row.update(gap_to_best=gap, p_optimum=None if row.get("status") != "sampled"
                           else (share if gap <= SOLVED_GAP else 0.0))
            row["tts99"] = time_to_target(row)
            out.append(row)
    return out


def time_to_target(row: dict[str, Any], target: float = 0.99) -> float | None:
    """Seconds to reach the best known objective with probability ``target`` (TTS99).

    A sampler's run of ``R`` reads in ``t`` seconds hits it per read with ``p``
    (``p_optimum``), so ``TTS = (t / R) · ln(1 − target) / ln(1 − p)``, at least one read's
    time; infinite when no read hit. A solver whose samples are not reads takes its time
    when it reached the best known objective, else infinite. ``None`` for error rows.
    """
    seconds, gap = row.get("wall_time"), row.get("gap_to_best")
    if row.get("status") == "error" or seconds is None:
        return None
    if row.get("status") != "sampled":
        return seconds if gap is not None and gap <= SOLVED_GAP else math.inf
    p = row.get("p_optimum") or 0.0
    per_read = seconds / max(row.get("num_reads", 1), 1)
    if p <= 0:
        return math.inf
    if p >= target:
        return per_read
    return per_read * math.log(1 - target) / math.log(1 - p)


# Facts some solvers report of their own (an embedded anneal's chains): averaged, and given
# a column, only where a row has them.
OPTIONAL_MEANS = {"chain_break_fraction": ("chain breaks", ".2f"),
                  "max_chain_length": ("longest chain", ".3g")}
_SUMMARY_FIELDS = ("instances", "errors", "infrastructure_errors", "wall_time", "gap_to_best",
                   "solved", "proven", "p_optimum", "feasible_fraction", "tts99", *OPTIONAL_MEANS)


def _other_axes(summary: list[dict[str, Any]], x: str) -> list[str]:
    """The grouping axes of a summary besides ``x``."""
    return [k for k in (summary[0] if summary else {}) if k not in _SUMMARY_FIELDS
            and k not in ("label", x)]


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _median(values):
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def grouping_axes(rows: list[dict[str, Any]], x: str) -> list[str]:
    """``x`` and every other grid axis whose value varies across the rows: the summary keeps
    them apart rather than average over them."""
    values = defaultdict(set)
    for row in rows:
        for key, value in {"seed": row.get("seed"), **row["instance_params"]}.items():
            values[key].add(json.dumps(value, sort_keys=True))
    others = [k for k in values if k != x and k != "seed" and len(values[k]) > 1]
    # Rows of different problem kinds are never averaged together, even where an axis of
    # the same name (points, frames) means something else in each.
    kinds = ["kind"] if len({row.get("kind") for row in rows}) > 1 else []
    return [x] + kinds + sorted(others)


def summarise(rows: list[dict[str, Any]], x: str) -> list[dict[str, Any]]:
    """Mean time, gap, solved share, p(optimum) and feasible share per solver label and per
    value of every varying grid axis (:func:`grouping_axes`). Errors are counted, and those
    of the infrastructure (a worker that died) apart."""
    axes = grouping_axes(rows, x)

    def value_of(row, axis):
        if axis in ("seed", "kind"):
            return row.get(axis)
        return row["instance_params"].get(axis)

    groups = defaultdict(list)
    for row in rows:
        groups[(row["label"], *(json.dumps(value_of(row, a)) for a in axes))].append(row)
    summary = []
    for key in sorted(groups, key=lambda k: (k[0], *[_sort_key(json.loads(v)) for v in k[1:]])):
        group = groups[key]
        ok = [r for r in group if r.get("status") != "error"]
        summary.append({
            "label": key[0], **{a: json.loads(v) for a, v in zip(axes, key[1:])},
            "instances": len(group), "errors": len(group) - len(ok),
            "infrastructure_errors": sum(r.get("error_kind") == "infrastructure" for r in group),
            "wall_time": _mean(r.get("wall_time") for r in ok),
            "gap_to_best": _mean(r.get("gap_to_best") for r in ok),
            "solved": _mean(float(r["gap_to_best"] is not None and r["gap_to_best"] <= SOLVED_GAP)
                            for r in ok),
            "proven": _mean(float(bool(r.get("exact"))) for r in ok),
            "p_optimum": _mean(r.get("p_optimum") for r in ok),
            "feasible_fraction": _mean(r.get("feasible_fraction") for r in ok),
            "tts99": _median(r.get("tts99") for r in ok),
            **{field: _mean(r.get(field) for r in ok) for field in OPTIONAL_MEANS},
        })
    return summary


def _sort_key(value):
    return (0, value) if isinstance(value, (int, float)) else (1, str(value))


def _fmt(value, spec=".3g"):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return format(value, spec)


def _fmt_time(value):
    return "∞" if value is not None and math.isinf(value) else _fmt(value)


def _cell(value) -> str:
    """A table cell: a pipe or a line break in a label would end the cell or the row."""
    text = "–" if value is None else str(value)
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def _fmt_gap(value):
    # A gap below the solved tolerance is rounding, not a gap: 5.99e-17 reads as 0.
    return "0" if value is not None and abs(value) <= SOLVED_GAP else _fmt(value)


_COLUMNS = ("instances", "errors", "time (s)", "gap to best", "solved", "proven optimal",
            "p(optimum)", "feasible", "TTS99 (s)")


def format_table(summary: list[dict[str, Any]], x: str) -> str:
    """The summary as a Markdown table, one column per grouping axis."""
    axes = [x] + _other_axes(summary, x)
    optional = [f for f in OPTIONAL_MEANS if any(s.get(f) is not None for s in summary)]
    header = ["solver", *axes, *_COLUMNS, *(OPTIONAL_MEANS[f][0] for f in optional)]
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |",
             "|---|" + "---:|" * (len(header) - 1)]
    for s in summary:
        values = " | ".join(_cell(s[a]) for a in axes)
        errors = f"{s['errors']}" + (f" ({s['infrastructure_errors']} lost)"
                                     if s["infrastructure_errors"] else "")
        lines.append(f"| {_cell(s['label'])} | {values} | {s['instances']} | {errors} | "
                     f"{_fmt(s['wall_time'])} | {_fmt_gap(s['gap_to_best'])} | {_fmt(s['solved'], '.0%')} | "
                     f"{_fmt(s['proven'], '.0%')} | "
                     f"{_fmt(s['p_optimum'], '.3f')} | {_fmt(s['feasible_fraction'], '.2f')} | "
                     f"{_fmt_time(s['tts99'])} |" + "".join(
                         f" {_fmt(s.get(f), OPTIONAL_MEANS[f][1])} |" for f in optional))
    return "\n".join(lines)


def plot_summary(summary: list[dict[str, Any]], x: str, path: Path) -> Path:
    """Time and gap per solver against ``x``, side by side, saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (ax_time, ax_gap) = plt.subplots(1, 2, figsize=(11, 4))
    others = _other_axes(summary, x)
    lines = dict.fromkeys((s["label"], *(s[k] for k in others)) for s in summary)
    colours = plt.get_cmap("tab20").colors
    markers = "os^vDP*Xhp<>"
    for index, line in enumerate(lines):
        style = {"color": colours[index % len(colours)], "marker": markers[index % len(markers)]}
        points = [s for s in summary if (s["label"], *(s[k] for k in others)) == line]
        label = line[0] + "".join(f", {k}={v}" for k, v in zip(others, line[1:]))
        points = [s for s in points if s[x] is not None]  # a kind without the x axis
        xs = [s[x] for s in points]
        times = [s["wall_time"] for s in points]
        gaps = [s["gap_to_best"] for s in points]
        ax_time.plot(xs, [np.nan if t is None else t for t in times], "-", label=label, **style)
        ax_gap.plot(xs, [np.nan if g is None else g for g in gaps], "-", label=label, **style)
    ax_time.set(xlabel=x, ylabel="wall time per instance (s)", yscale="log", title="time")
    ax_gap.set(xlabel=x, ylabel="relative gap to best known", yscale="symlog",
               title="gap (0 = optimum)")
    ax_gap.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax_gap.set_ylim(bottom=0)
    ax_time.legend(fontsize=8)
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
    return path


def report_paths(output: Path) -> dict[str, Path]:
    """Where :func:`write_reports` writes beside the rows file ``output``."""
    stem = Path(output).with_suffix("")
    return {"csv": Path(f"{stem}.rows.csv"), "table": Path(f"{stem}.summary.md"),
            "plot": Path(f"{stem}.png")}


def write_reports(rows: list[dict[str, Any]], output: Path, x: str, plots: bool = True) -> dict:
    """Write ``<output>.summary.csv`` (every row, annotated), ``.summary.md`` and the plot."""
    annotated = annotate(rows)
    summary = summarise(annotated, x)
    table = format_table(summary, x)
    fields = sorted({k for r in annotated for k in r})
    paths = report_paths(output)

    def write_csv(temporary: str) -> None:
        with open(temporary, "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=fields)
            writer.writeheader()
            writer.writerows(annotated)

    write_atomic(paths["csv"], write_csv)
    write_text_atomic(paths["table"], table + "\n")
    if plots and summary:
        plot_summary(summary, x, paths["plot"])
    else:
        del paths["plot"]
    return {"summary": summary, "table": table, "paths": paths}
