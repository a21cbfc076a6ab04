"""The report's shared state and caption helpers: what every section reads and says.

:class:`ReportContext` holds the results, options and the output being written; the
functions below turn summaries into the phrases captions share (sample sizes, missing
values, ranges, bands, fixed parameters). :mod:`~wospp_des.analysis.report_sections`
writes the sections with them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wospp_des.analysis.load import Results
from wospp_des.analysis.markdown import (
    escape_text,
    estimate_text,
    parameter_list,
)
from wospp_des.analysis.outcomes import (
    applicable_mask,
    interval_method,
)
from wospp_des.analysis.selection import group_frames

__all__ = [
    "DEVIATION",
    "LOSS_KEY",
    "SIZE_KEY",
    "TIMER_KEY",
    "ReportContext",
    "band_text",
    "excluded_text",
    "fixed_text",
    "has_curve",
    "is_time",
    "missing_text",
    "n_text",
    "no_curve_text",
    "outcome_axis",
    "range_text",
    "thin",
    "wide_summary",
]

#: Swept key of the resilience curves.
LOSS_KEY = "channel.p_loss"
#: Swept keys of the size-estimation surface (paper figure 9).
SIZE_KEY = "topology.n"
TIMER_KEY = "params.tp_max"
#: Derived column: percentage deviation of ``n_est_mean`` from the true size.
DEVIATION = "n_est_deviation_pct"
#: Run facts that describe the setup, and the prefix of the swept keys they follow from.
SETUP_FACTS = {
    "n_agents": ("topology.",),
    "n_edges": ("topology.",),
    "horizon": ("experiment.horizon", "params.tp_max"),
}


@dataclass
class ReportContext:
    """What a report is being built from, and what it has written so far."""

    results: Results
    runs: pd.DataFrame
    out_dir: Path
    level: float
    include_failed: bool
    max_lines: int
    lines: list[str] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)

    @property
    def varying(self) -> list[str]:
        """Swept keys that take two or more values among the analysed runs.

        A key that some points do not set (NaN there: a Gilbert-Elliott parameter in a
        sweep over whole channel tables) varies too, so figures label points by it.
        """
        return [key for key in self.results.sweep_keys if self.runs[key].nunique(dropna=False) > 1]

    def drawn(self, metrics: Sequence[str]) -> list[str]:
        """The metrics worth a figure: not constant over the analysed runs, and not a
        fact of the setup (``n_agents``, ``n_edges``, ``horizon``) unless a key it
        follows from is swept.
        """
        varying = self.varying
        shown = []
        for metric in metrics:
            values = self.applicable(metric)[metric]
            if values.nunique() < 2:
                continue
            follows = SETUP_FACTS.get(metric)
            if follows is not None and not any(k.startswith(follows) for k in varying):
                continue
            shown.append(metric)
        return shown

    @property
    def ci_text(self) -> str:
        """The intervals' description for captions (their method depends on the metric)."""
        return (
            f"{self.level * 100:g}% confidence interval (percentile bootstrap for metrics "
            "that cannot be negative, Student t for signed ones)"
        )

    def metric_ci_text(self, metric: str, values: Any = ()) -> str:
        """The interval of one metric, named by its method."""
        method = interval_method(metric, values)
        name = "percentile bootstrap" if method == "bootstrap" else "Student t"
        return f"{self.level * 100:g}% confidence interval ({name})"

    def applicable(self, column: str) -> pd.DataFrame:
        """The analysed runs a result column applies to (``outcomes.applicable_mask``)."""
        return self.runs[applicable_mask(self.runs, column)]


def wide_summary(
    runs: pd.DataFrame, long: pd.DataFrame, metrics: Sequence[str], keys: list[str]
) -> pd.DataFrame:
    """One row per parameter point: the keys, the run count, ``mean [low, high]`` per metric.

    A metric was summarised over the runs it applies to, so a point may have no row for
    it (``n/a``); a time to a condition says in how many runs it was reached.
    """
    points = [(*key, len(frame)) for key, frame in group_frames(runs, keys)]
    wide = pd.DataFrame(points, columns=[*keys, "runs"])
    if keys:
        wide = wide.sort_values(keys, kind="stable").reset_index(drop=True)
    for metric in metrics:
        rows = long[long["metric"] == metric]
        texts = []
        for _, row in rows.iterrows():
            text = estimate_text(row["mean"], row["ci_low"], row["ci_high"])
            if is_time(metric):
                text += f" (reached {int(row['n'])}/{int(row['n'] + row['n_missing'])})"
            texts.append(text)
        cells = rows[keys].assign(**{metric: texts}) if keys else None
        if cells is None:
            wide[metric] = texts[0] if texts else "n/a"
            continue
        wide = wide.merge(cells, on=keys, how="left")
        wide[metric] = wide[metric].fillna("n/a")
    return wide


def is_time(metric: str) -> bool:
    """Whether ``metric`` is a time to a condition (``time_to_...``)."""
    return metric.startswith("time_to_")


def outcome_axis(runs: pd.DataFrame, keys: list[str]) -> str | None:
    """The x axis of an outcome's figure: p_loss if swept, else the last numeric key."""
    if LOSS_KEY in keys:
        return LOSS_KEY
    numeric = [
        key
        for key in keys
        if pd.api.types.is_numeric_dtype(runs[key]) and not pd.api.types.is_bool_dtype(runs[key])
    ]
    if numeric:
        return numeric[-1]
    return keys[-1] if keys else None


def excluded_text(report: ReportContext, runs: pd.DataFrame, column: str) -> str:
    """Says how many analysed runs a column does not apply to (other primitives)."""
    excluded = len(report.runs) - len(runs)
    if excluded == 0:
        return ""
    unit = "run" if excluded == 1 else "runs"
    return (
        f"{excluded} {unit} of primitives that do not report {escape_text(column)} are left out "
        "(not applicable). "
    )


def has_curve(summary: pd.DataFrame, x: str, hue: list[str]) -> bool:
    """Whether some line of ``hue`` has a mean at two or more values of ``x``.

    When none has (the swept points differ in several keys at once, as the entries of
    a swept table do), a figure against ``x`` would only scatter single points.
    """
    known = summary[summary["mean"].notna()]
    if not hue:
        return bool(known[x].nunique() > 1)
    return bool((known.groupby(hue, dropna=False)[x].nunique() > 1).any())


def no_curve_text(keys: Sequence[str], x: str) -> str:
    """Why a section has no figure: no line has two values of ``x`` (names escaped)."""
    together = f" ({escape_text(', '.join(keys))})" if keys else ""
    return (
        f"No figure: no line has values at two settings of {escape_text(x)}; the swept points differ "
        f"in several keys at once{together}, as the entries of a swept table do. The "
        "summary table gives every point."
    )


def thin(summary: pd.DataFrame, keys: list[str], max_lines: int) -> tuple[pd.DataFrame, str]:
    """Keep at most ``max_lines`` evenly spaced groups of ``keys``; say so if any dropped."""
    if not keys:
        return summary, ""
    groups = summary[keys].drop_duplicates().sort_values(keys).reset_index(drop=True)
    if len(groups) <= max_lines:
        return summary, ""
    chosen = np.unique(np.linspace(0, len(groups) - 1, max_lines).round().astype(int))
    kept = groups.iloc[chosen]
    shown = summary.merge(kept, on=keys, how="inner")
    return shown, f"Showing {len(kept)} of {len(groups)} parameter points, evenly spaced. "


def n_text(summary: pd.DataFrame) -> str:
    """The runs per point of a summary, as a caption phrase."""
    counts = summary["n"].to_numpy()
    if counts.size == 0:
        return "no runs"
    low, high = int(counts.min()), int(counts.max())
    unit = "run" if high == 1 else "runs"
    return f"{low} {unit} per point" if low == high else f"{low}–{high} runs per point"


def missing_text(report: ReportContext, summary: pd.DataFrame, metric: str) -> str:
    """Counts the runs left out: not applicable, and (for times) never reached."""
    applicable = report.applicable(metric)
    text = excluded_text(report, applicable, metric)
    missing = int(summary["n_missing"].sum())
    total = int(summary["n"].sum()) + missing
    if is_time(metric):
        reached = summary["n"].to_numpy()
        totals = (summary["n"] + summary["n_missing"]).to_numpy()
        per_point = (
            f"; per point {int(reached.min())}–{int(reached.max())} of {range_text(totals)}"
            if len(summary) > 1
            else ""
        )
        return text + (
            f"The condition was reached in {total - missing} of {total} runs{per_point}; "
            "mean and interval are over the runs that reached it (the others never did "
            "and have no time). "
        )
    if missing == 0:
        return text
    return text + f"{missing} of {total} runs have no value and are left out. "


def range_text(values: np.ndarray) -> str:
    """``"a–b"`` of integer counts (one number when all are equal)."""
    low, high = int(values.min()), int(values.max())
    return f"{low}" if low == high else f"{low}–{high}"


def band_text(report: ReportContext, metric: str, series: pd.DataFrame) -> str:
    """The interval of a series' bands, by the method its values get."""
    values = series.loc[series["metric"] == metric, "value"].to_numpy(dtype=float)
    return report.metric_ci_text(metric, values)


def fixed_text(report: ReportContext) -> str:
    """The fixed parameters of the results, as a caption phrase."""
    return parameter_list(report.results.fixed_parameters)
