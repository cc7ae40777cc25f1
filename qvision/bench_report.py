"""Turning benchmark rows into gaps, a summary table and plots."""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["annotate", "summarise", "format_table", "plot_summary", "write_reports"]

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
            out.append(row)
    return out


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarise(rows: list[dict[str, Any]], x: str) -> list[dict[str, Any]]:
    """Mean time, gap, solved share, p(optimum) and feasible share per solver label and ``x``."""
    groups = defaultdict(list)
    for row in rows:
        groups[(row["label"], row["instance_params"].get(x))].append(row)
    summary = []
    for (label, value), group in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        ok = [r for r in group if r.get("status") != "error"]
        summary.append({
            "label": label, x: value, "instances": len(group), "errors": len(group) - len(ok),
            "wall_time": _mean(r.get("wall_time") for r in ok),
            "gap_to_best": _mean(r.get("gap_to_best") for r in ok),
            "solved": _mean(float(r["gap_to_best"] is not None and r["gap_to_best"] <= SOLVED_GAP)
                            for r in ok),
            "proven": _mean(float(bool(r.get("exact"))) for r in ok),
            "p_optimum": _mean(r.get("p_optimum") for r in ok),
            "feasible_fraction": _mean(r.get("feasible_fraction") for r in ok),
        })
    return summary


def _fmt(value, spec=".3g"):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return format(value, spec)


def format_table(summary: list[dict[str, Any]], x: str) -> str:
    """The summary as a Markdown table."""
    lines = [f"| solver | {x} | instances | errors | time (s) | gap to best | solved | proven "
             "optimal | p(optimum) | feasible |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for s in summary:
        lines.append(f"| {s['label']} | {s[x]} | {s['instances']} | {s['errors']} | "
                     f"{_fmt(s['wall_time'])} | {_fmt(s['gap_to_best'])} | {_fmt(s['solved'], '.0%')} | "
                     f"{_fmt(s['proven'], '.0%')} | "
                     f"{_fmt(s['p_optimum'], '.3f')} | {_fmt(s['feasible_fraction'], '.2f')} |")
    return "\n".join(lines)


def plot_summary(summary: list[dict[str, Any]], x: str, path: Path) -> Path:
    """Time and gap per solver against ``x``, side by side, saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_time, ax_gap) = plt.subplots(1, 2, figsize=(11, 4))
    for label in dict.fromkeys(s["label"] for s in summary):
        points = [s for s in summary if s["label"] == label]
        xs = [s[x] for s in points]
        times = [s["wall_time"] for s in points]
        gaps = [s["gap_to_best"] for s in points]
        ax_time.plot(xs, [np.nan if t is None else t for t in times], "o-", label=label)
        ax_gap.plot(xs, [np.nan if g is None else g for g in gaps], "o-", label=label)
    ax_time.set(xlabel=x, ylabel="wall time per instance (s)", yscale="log", title="time")
    ax_gap.set(xlabel=x, ylabel="relative gap to best known", yscale="symlog",
               title="gap (0 = optimum)")
    ax_gap.set_ylim(bottom=0)
    ax_time.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_reports(rows: list[dict[str, Any]], output: Path, x: str, plots: bool = True) -> dict:
    """Write ``<output>.summary.csv`` (every row, annotated), ``.summary.md`` and the plot."""
    annotated = annotate(rows)
    summary = summarise(annotated, x)
    table = format_table(summary, x)
    stem = output.with_suffix("")
    fields = sorted({k for r in annotated for k in r})
    with open(f"{stem}.rows.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(annotated)
    Path(f"{stem}.summary.md").write_text(table + "\n")
    paths = {"csv": Path(f"{stem}.rows.csv"), "table": Path(f"{stem}.summary.md")}
    if plots and summary:
        paths["plot"] = plot_summary(summary, x, Path(f"{stem}.png"))
    return {"summary": summary, "table": table, "paths": paths}
