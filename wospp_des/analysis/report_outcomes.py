"""The outcomes section of a results report: success rates with Wilson intervals.

:func:`write_outcomes` rates every boolean outcome column (``leader_found``,
``synced``, ...) per parameter point over the runs it applies to, draws the rates
against a swept key where a line has two values of it, and writes
``outcome_<column>.csv`` and its figure.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from wospp_des.analysis import figures
from wospp_des.analysis.labels import axis_label
from wospp_des.analysis.markdown import escape_text, format_value, markdown_table, sentence, slug
from wospp_des.analysis.outcomes import outcome_columns, success_rates
from wospp_des.analysis.report_context import (
    ReportContext,
    excluded_text,
    fixed_text,
    has_curve,
    n_text,
    outcome_axis,
    thin,
)

__all__ = ["write_outcomes"]


def write_outcomes(report: ReportContext) -> None:
    """Success rates of boolean outcome columns with Wilson intervals; ``outcome_<column>.*``.

    Each column is rated over the runs it applies to (those with a value: runs of other
    primitives are left out), per point of the keys that still vary among them, and
    drawn against ``channel.p_loss`` when it is swept, else against the last swept
    numeric key (a line per other key).
    """
    columns = outcome_columns(report.runs)
    if not columns:
        return
    report.lines += [
        "## Outcomes",
        "",
        "Share of runs in which each outcome holds at the horizon, per parameter point, "
        f"with its {report.level * 100:g}% Wilson score interval; only the runs of "
        "primitives that report the outcome count.",
        "",
    ]
    for column in columns:
        runs = report.applicable(column)
        keys = [key for key in report.varying if runs[key].nunique(dropna=False) > 1]
        table = success_rates(runs, column, keys, level=report.level)
        csv = report.out_dir / f"outcome_{slug(column)}.csv"
        table.to_csv(csv, index=False)
        report.lines += [f"### {escape_text(column)}", ""]
        x = outcome_axis(runs, keys)
        hue = [key for key in keys if key != x]
        if x is not None and has_curve(table.rename(columns={"rate": "mean"}), x, hue):
            shown, note = thin(table, hue, report.max_lines)
            curve = shown.rename(columns={"rate": "mean"})
            png = figures.plot_against(
                curve,
                report.out_dir / f"outcome_{slug(column)}_vs_{slug(x)}.png",
                x=x,
                metric=column,
                by=hue,
                y_limits=(0.0, 1.0),
                dodge=0.01,
            )
            report.written.append(png)
            caption = (
                f"{escape_text(axis_label(column))} against {escape_text(axis_label(x))}; "
                "points: share of runs "
                f"({n_text(table)}), bars: {report.level * 100:g}% Wilson score interval"
                + (" (lines shifted slightly along x to keep the bars apart)" if hue else "")
                + ". "
                f"{excluded_text(report, runs, column)}{note}Fixed: {fixed_text(report)}."
            )
            report.lines += [
                f"![{escape_text(column)} against {escape_text(x)}]({png.name})",
                "",
                f"*{sentence(caption)}*",
                "",
            ]
        elif len(runs) < len(report.runs):
            report.lines += [sentence(excluded_text(report, runs, column)), ""]
        report.written.append(csv)
        rows = table[keys].copy() if keys else pd.DataFrame(index=table.index)
        rows["runs"] = table["n"]
        rows["holds in"] = table["successes"]
        rows["rate"] = table["rate"]
        rows["interval"] = [
            "–" if np.isnan(low) else f"[{format_value(low, 3)}, {format_value(high, 3)}]"
            for low, high in zip(table["ci_low"], table["ci_high"], strict=True)
        ]
        report.lines += [
            f"All values in [{csv.name}]({csv.name}).",
            "",
            markdown_table(rows),
            "",
        ]
