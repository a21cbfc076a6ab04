"""A Markdown report with figures for one results directory.

:func:`write_report` reads a results directory (see :mod:`wospp_des.analysis.load`),
chooses figures from the columns present and writes PNG files, CSV tables and
``report.md`` into an output folder:

* summary metrics per parameter point (table, ``summary.csv``);
* each metric time series against time, one line per parameter point, with confidence
  bands (paper figures 5, 8 and 12), plus ``series_<metric>.csv``;
* every summary metric against ``channel.p_loss``, one line per topology or other
  parameter point, when the loss is swept (the resilience curve), with the smallest loss
  at which the metric differs significantly from the lossless case;
* the percentage deviation of ``n_est_mean`` from ``n_true`` against ``topology.n`` and
  ``params.tp_max`` as a heat map when both are swept (paper figure 9), or as a curve
  against the one of them that is swept;
* convergence times (summary columns named ``time_to_*``) against each other swept
  parameter.

Failed runs are left out unless asked for; a sweep with one point gives tables and
series, and no curves.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wospp_des.analysis import figures
from wospp_des.analysis.labels import GROUND_TRUTH_COLUMNS, axis_label, summary_metric_columns
from wospp_des.analysis.load import Results, load_results
from wospp_des.analysis.markdown import format_value, markdown_table, parameter_list
from wospp_des.analysis.stats import (
    first_significant_difference,
    ok_runs,
    percent_deviation,
    summarize,
    summarize_series,
)
from wospp_des.errors import ConfigError

__all__ = ["write_report"]

#: Swept key of the resilience curves.
LOSS_KEY = "channel.p_loss"
#: Swept keys of the size-estimation surface (paper figure 9).
SIZE_KEY = "topology.n"
TIMER_KEY = "params.tp_max"
#: Derived column: percentage deviation of ``n_est_mean`` from the true size.
DEVIATION = "n_est_deviation_pct"


@dataclass
class _Report:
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
        """Swept keys that take two or more values among the analysed runs."""
        return [key for key in self.results.sweep_keys if self.runs[key].nunique() > 1]

    @property
    def ci_text(self) -> str:
        return f"{self.level * 100:g}% confidence interval (Student t)"


def write_report(
    results_dir: str | Path,
    out_dir: str | Path,
    *,
    level: float = 0.95,
    include_failed: bool = False,
    max_lines: int = 12,
) -> list[Path]:
    """Write ``report.md``, PNG figures and CSV tables for a results directory.

    Parameters
    ----------
    results_dir
        A directory written by ``wospp run CONFIG --out DIR``.
    out_dir
        Folder for the report (created if needed; may be inside ``results_dir``).
    level
        Confidence level of intervals and bands, in (0, 1).
    include_failed
        Keep runs whose status is not ``"ok"`` (they are left out by default).
    max_lines
        Most lines drawn in one figure; beyond it, evenly spaced parameter points are
        drawn and the caption says how many are shown.

    Returns
    -------
    list of pathlib.Path
        The files written: figures and CSV tables in the order they appear in the
        report, then ``report.md``.

    Raises
    ------
    ConfigError
        If ``results_dir`` is not a results directory (see
        :func:`~wospp_des.analysis.load.load_results`) or ``level`` is not in (0, 1).
    ModuleNotFoundError
        If matplotlib is not installed (its ``name`` is ``"matplotlib"``).
    """
    if not 0.0 < level < 1.0:
        raise ConfigError(f"confidence level must be in (0, 1), got {level!r}")
    results = load_results(results_dir)
    runs = ok_runs(results.runs, include_failed).copy()
    runs = _with_derived_columns(runs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = _Report(results, runs, out, level, include_failed, max(1, max_lines))
    _write_header(report)
    if runs.empty:
        report.lines += ["", "No runs to analyse: no run has status ok.", ""]
    else:
        _write_summary(report)
        _write_series(report)
        _write_resilience(report)
        _write_size_surface(report)
        _write_convergence(report)
    path = out / "report.md"
    path.write_text("\n".join(report.lines).rstrip() + "\n", encoding="utf-8")
    return [*report.written, path]


# --- sections ------------------------------------------------------------------------


def _write_header(report: _Report) -> None:
    results = report.results
    all_runs = results.runs
    failed = int((all_runs["status"] != "ok").sum())
    lines = report.lines
    lines += [f"# Report: {results.name}", ""]
    lines.append(
        f"Results folder `{results.path.name}`: {len(all_runs)} runs, "
        f"{len(all_runs) - failed} ok, {failed} failed"
        + (" (failed runs included)." if report.include_failed and failed else ".")
    )
    for column in ("version", "config_hash"):
        if column in all_runs.columns:
            values = ", ".join(sorted(all_runs[column].dropna().astype(str).unique()))
            lines.append(f"{column.replace('_', ' ').capitalize()}: {values or '–'}.")
    lines.append("")
    if results.sweep_keys:
        lines += ["## Sweep", ""]
        rows = [
            (key, ", ".join(format_value(v) for v in sorted(all_runs[key].dropna().unique())))
            for key in results.sweep_keys
        ]
        lines += [markdown_table(pd.DataFrame(rows), ["swept key", "values"]), ""]
    fixed = results.fixed_parameters
    lines += ["## Fixed parameters", ""]
    if fixed:
        frame = pd.DataFrame(list(fixed.items()))
        lines += [markdown_table(frame, ["parameter", "value"]), ""]
    else:
        lines += ["None recorded.", ""]
    if failed:
        columns = ["run_id", *results.sweep_keys, "error"]
        columns = [column for column in columns if column in all_runs.columns]
        failures = all_runs.loc[all_runs["status"] != "ok", columns].head(20).copy()
        if "error" in failures.columns:
            failures["error"] = failures["error"].astype(str).str.slice(0, 120)
        lines += ["## Failed runs", ""]
        if failed > 20:
            lines += [f"The first 20 of {failed}.", ""]
        lines += [markdown_table(failures), ""]


def _write_summary(report: _Report) -> None:
    metrics = summary_metric_columns(report.runs)
    if not metrics:
        return
    keys = list(report.results.sweep_keys)
    tables = []
    for metric in metrics:
        summary = summarize(report.runs, metric, keys, level=report.level)
        tables.append(summary.assign(metric=metric))
    long = pd.concat(tables, ignore_index=True)
    csv = report.out_dir / "summary.csv"
    long[["metric", *keys, "n", "n_missing", "mean", "std", "sem", "ci_low", "ci_high"]].to_csv(
        csv, index=False
    )
    report.written.append(csv)
    wide = _wide_summary(long, metrics, keys)
    report.lines += [
        "## Summary metrics",
        "",
        f"Mean over runs per parameter point, with the {report.ci_text} in brackets; "
        f"`runs` counts the analysed runs. Fixed: {_fixed_text(report)}. "
        f"All values in [{csv.name}]({csv.name}).",
        "",
        markdown_table(wide),
        "",
    ]


def _write_series(report: _Report) -> None:
    series_metrics = report.results.metrics
    series_metrics = series_metrics[series_metrics["run_id"].isin(report.runs["run_id"])]
    names = sorted(series_metrics.loc[series_metrics["value"].notna(), "metric"].unique())
    if not names:
        return
    keys = report.varying
    report.lines += ["## Metrics over time", ""]
    for name in names:
        summary = summarize_series(
            series_metrics, report.runs, name, keys, level=report.level, include_failed=True
        )
        csv = report.out_dir / f"series_{_slug(name)}.csv"
        summary.to_csv(csv, index=False)
        shown, note = _thin(summary, keys, report.max_lines)
        png = figures.plot_series(
            shown, report.out_dir / f"series_{_slug(name)}.png", metric=name, by=keys
        )
        report.written += [png, csv]
        caption = (
            f"{axis_label(name)} against time (steps); lines: mean over runs "
            f"({_n_text(summary)}), bands: {report.ci_text}. {note}"
            f"Fixed: {_fixed_text(report)}."
        )
        # The summary is sorted by the keys, then time: the last row of each point.
        last = summary.groupby(keys, dropna=False).tail(1) if keys else summary.tail(1)
        last = last[[*keys, "time", "n", "mean", "ci_low", "ci_high"]]
        report.lines += [
            f"### {name}",
            "",
            f"![{name} against time]({png.name})",
            "",
            f"*{_sentence(caption)}*",
            "",
            f"At the last sample (all samples in [{csv.name}]({csv.name})):",
            "",
            markdown_table(last, [*keys, "time (steps)", "runs", "mean", "ci low", "ci high"]),
            "",
        ]


def _write_resilience(report: _Report) -> None:
    if LOSS_KEY not in report.varying:
        return
    if not pd.api.types.is_numeric_dtype(report.runs[LOSS_KEY]):
        return
    metrics = summary_metric_columns(report.runs, exclude=GROUND_TRUTH_COLUMNS)
    if not metrics:
        return
    hue = [key for key in report.varying if key != LOSS_KEY]
    losses = np.sort(report.runs[LOSS_KEY].dropna().unique())
    baseline = 0.0 if np.isclose(losses, 0.0).any() else float(losses[0])
    report.lines += [
        "## Resilience to signal loss",
        "",
        "Each summary metric against the loss probability p_loss, one line per "
        + (f"value of {', '.join(hue)}" if hue else "experiment")
        + ".",
        "",
    ]
    differences = []
    for metric in metrics:
        plotted = _write_curve(
            report,
            metric,
            LOSS_KEY,
            hue,
            stem=f"resilience_{_slug(metric)}",
            x_text="signal loss probability p_loss",
            x_alt="p_loss",
        )
        if not plotted:
            continue
        first = first_significant_difference(
            report.runs, metric, x=LOSS_KEY, baseline=baseline, by=hue
        )
        differences.append(first.assign(metric=metric))
    if differences:
        table = pd.concat(differences, ignore_index=True)
        table = table[
            ["metric", *hue, "n_baseline", "mean_baseline", "x_first", "mean_at_first", "p_value"]
        ]
        report.lines += [
            "### Smallest loss with a significant change",
            "",
            f"For each metric, the smallest p_loss at which it differs from p_loss = "
            f"{format_value(baseline)} (two-sided Welch t-test, α = 0.05, no correction "
            "for testing several loss values); – means no tested loss differs.",
            "",
            markdown_table(
                table,
                [
                    "metric",
                    *hue,
                    "baseline runs",
                    "baseline mean",
                    "first p_loss",
                    "mean there",
                    "p-value",
                ],
            ),
            "",
        ]


def _write_size_surface(report: _Report) -> None:
    if DEVIATION not in report.runs.columns or report.runs[DEVIATION].isna().all():
        return
    swept = [key for key in (SIZE_KEY, TIMER_KEY) if key in report.varying]
    if len(swept) == 1:
        _write_size_curve(report, swept[0])
    if len(swept) != 2:
        return
    others = [key for key in report.varying if key not in (SIZE_KEY, TIMER_KEY)]
    summary = summarize(report.runs, DEVIATION, [*others, SIZE_KEY, TIMER_KEY], level=report.level)
    truth = "n_true" if "n_true" in report.results.runs.columns else SIZE_KEY
    report.lines += [
        "## Size estimation error (paper figure 9)",
        "",
        f"Percentage deviation 100·(N_est − N)/N of `n_est_mean` from `{truth}`, mean over "
        "runs, against swarm size N and timer maximum tp_max; negative values are "
        "underestimates.",
        "",
    ]
    finite = summary["mean"].abs()
    limit = float(finite.max()) if finite.notna().any() else None
    for key, frame in _groups(summary, others):
        held = dict(zip(others, key, strict=True))
        pivot = frame.pivot_table(index=SIZE_KEY, columns=TIMER_KEY, values="mean", dropna=False)
        suffix = "_".join(_slug(f"{k}-{format_value(v)}") for k, v in zip(others, key, strict=True))
        png = figures.plot_heatmap(
            pivot,
            report.out_dir / f"size_deviation{'_' + suffix if suffix else ''}.png",
            value_label=axis_label(DEVIATION),
            title="deviation of N_est from N" + (f" ({parameter_list(held)})" if held else ""),
            limit=limit,
        )
        report.written.append(png)
        caption = (
            f"Mean deviation of N_est from N (%) per (N, tp_max) over runs "
            f"({_n_text(frame)}). "
            + (f"Held at {parameter_list(held)}. " if held else "")
            + f"Fixed: {_fixed_text(report)}."
        )
        table = pivot.reset_index()
        headers = ["N (rows) / tp_max (steps)", *(format_value(v) for v in pivot.columns)]
        report.lines += [
            f"![deviation of N_est from N]({png.name})",
            "",
            f"*{_sentence(caption)}*",
            "",
            markdown_table(table, headers),
            "",
        ]


def _write_size_curve(report: _Report, x: str) -> None:
    """The size-estimation error against N or tp_max when only one of them is swept."""
    hue = [key for key in report.varying if key != x]
    summary = summarize(report.runs, DEVIATION, [*hue, x], level=report.level)
    shown, note = _thin(summary, hue, report.max_lines)
    png = figures.plot_against(
        shown,
        report.out_dir / f"size_deviation_vs_{_slug(x)}.png",
        x=x,
        metric=DEVIATION,
        by=hue,
        title="deviation of N_est from N",
    )
    report.written.append(png)
    caption = (
        f"Percentage deviation 100·(N_est − N)/N of `n_est_mean` against {axis_label(x)}; "
        f"points: mean over runs ({_n_text(summary)}), bars: {report.ci_text}. {note}"
        f"Fixed: {_fixed_text(report)}."
    )
    report.lines += [
        "## Size estimation error",
        "",
        f"![deviation of N_est from N against {x}]({png.name})",
        "",
        f"*{caption}*",
        "",
    ]


def _write_convergence(report: _Report) -> None:
    metrics = [m for m in summary_metric_columns(report.runs) if m.startswith("time_to_")]
    xs = [key for key in report.varying if key != LOSS_KEY]
    if not metrics or not xs:
        return
    report.lines += [
        "## Convergence times",
        "",
        "Mean time to converge against each swept parameter"
        + (" (against p_loss see the resilience section)" if LOSS_KEY in report.varying else "")
        + ". Runs that never converged have no time and are left out of the mean; the "
        "captions count them.",
        "",
    ]
    for metric in metrics:
        for x in xs:
            _write_curve(
                report,
                metric,
                x,
                [key for key in report.varying if key != x],
                stem=f"convergence_{_slug(metric)}_vs_{_slug(x)}",
                x_text=axis_label(x),
                x_alt=x,
            )


def _write_curve(
    report: _Report,
    metric: str,
    x: str,
    hue: list[str],
    *,
    stem: str,
    x_text: str,
    x_alt: str,
) -> bool:
    """Add the figure of a metric's mean against ``x`` (a line per ``hue``) and its caption.

    The figure is ``<stem>.png``; ``x_text`` names ``x`` in the caption, ``x_alt`` in the
    image's alt text. Returns False, adding nothing, when the metric has no value.
    """
    summary = summarize(report.runs, metric, [*hue, x], level=report.level)
    if summary["mean"].notna().sum() == 0:
        return False
    shown, note = _thin(summary, hue, report.max_lines)
    png = figures.plot_against(shown, report.out_dir / f"{stem}.png", x=x, metric=metric, by=hue)
    report.written.append(png)
    caption = (
        f"{axis_label(metric)} against {x_text}; points: mean over runs "
        f"({_n_text(summary)}), bars: {report.ci_text}. {_missing_text(summary, metric)}"
        f"{note}Fixed: {_fixed_text(report)}."
    )
    report.lines += [
        f"![{metric} against {x_alt}]({png.name})",
        "",
        f"*{_sentence(caption)}*",
        "",
    ]
    return True


# --- helpers -------------------------------------------------------------------------


def _with_derived_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """Add ``n_est_deviation_pct`` when the size estimate and the true size are present."""
    if "n_est_mean" not in runs.columns or DEVIATION in runs.columns:
        return runs
    truth = "n_true" if "n_true" in runs.columns else SIZE_KEY
    if truth not in runs.columns or not pd.api.types.is_numeric_dtype(runs[truth]):
        return runs
    return runs.assign(**{DEVIATION: percent_deviation(runs, "n_est_mean", truth)})


def _wide_summary(long: pd.DataFrame, metrics: Sequence[str], keys: list[str]) -> pd.DataFrame:
    """One row per parameter point: the keys, the run count, ``mean [low, high]`` per metric."""
    # Every metric was summarised over the same runs and keys, so the groups line up.
    first = long[long["metric"] == metrics[0]].reset_index(drop=True)
    columns: dict[str, Any] = {key: first[key] for key in keys}
    columns["runs"] = first["n"] + first["n_missing"]
    for metric in metrics:
        rows = long[long["metric"] == metric].reset_index(drop=True)
        columns[metric] = [
            _estimate_text(mean, low, high)
            for mean, low, high in zip(rows["mean"], rows["ci_low"], rows["ci_high"], strict=True)
        ]
    return pd.DataFrame(columns)


def _estimate_text(mean: float, low: float, high: float) -> str:
    if math.isnan(mean):
        return "–"
    if math.isnan(low) or math.isnan(high):
        return format_value(mean)
    return f"{format_value(mean)} [{format_value(low)}, {format_value(high)}]"


def _thin(summary: pd.DataFrame, keys: list[str], max_lines: int) -> tuple[pd.DataFrame, str]:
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


def _groups(frame: pd.DataFrame, keys: list[str]) -> list[tuple[tuple, pd.DataFrame]]:
    if not keys:
        return [((), frame)]
    grouped = frame.groupby(keys, dropna=False, sort=True)
    return [(key if isinstance(key, tuple) else (key,), part) for key, part in grouped]


def _n_text(summary: pd.DataFrame) -> str:
    counts = summary["n"].to_numpy()
    if counts.size == 0:
        return "no runs"
    low, high = int(counts.min()), int(counts.max())
    unit = "run" if high == 1 else "runs"
    return f"{low} {unit} per point" if low == high else f"{low}–{high} runs per point"


def _missing_text(summary: pd.DataFrame, metric: str) -> str:
    missing = int(summary["n_missing"].sum())
    if missing == 0:
        return ""
    total = int(summary["n"].sum()) + missing
    reason = " (never converged)" if metric.startswith("time_to_") else ""
    return f"{missing} of {total} runs have no value{reason} and are left out. "


def _fixed_text(report: _Report) -> str:
    return parameter_list(report.results.fixed_parameters)


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text.replace(".", "-")).strip("-") or "metric"
