"""The sections of a results report: what each one computes, draws and writes.

Every section reads the :class:`ReportContext` built by
:func:`~wospp_des.analysis.report.write_report`, appends its Markdown lines to it and
records the figures and CSV tables it wrote.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from wospp_des.analysis import figures
from wospp_des.analysis.labels import GROUND_TRUTH_COLUMNS, axis_label, summary_metric_columns
from wospp_des.analysis.markdown import (
    escape_text,
    format_value,
    markdown_table,
    parameter_list,
    sentence,
    slug,
)
from wospp_des.analysis.report_energy import write_energy
from wospp_des.analysis.report_outcomes import write_outcomes
from wospp_des.analysis.selection import group_frames
from wospp_des.analysis.significance import first_significant_difference
from wospp_des.analysis.summaries import summarize, summarize_series

__all__ = [
    "DEVIATION",
    "LOSS_KEY",
    "SECTIONS",
    "SIZE_KEY",
    "TIMER_KEY",
    "ReportContext",
    "write_convergence",
    "write_header",
    "write_outcomes",
    "write_resilience",
    "write_series",
    "write_size_surface",
    "write_summary",
]

from wospp_des.analysis.report_context import (
    DEVIATION,
    LOSS_KEY,
    SIZE_KEY,
    TIMER_KEY,
    ReportContext,
    band_text,
    fixed_text,
    has_curve,
    missing_text,
    n_text,
    no_curve_text,
    thin,
    wide_summary,
)


def write_header(report: ReportContext) -> None:
    """Title, run counts, swept keys, fixed parameters and the failed runs."""
    results = report.results
    all_runs = results.runs
    failed = int((all_runs["status"] != "ok").sum())
    lines = report.lines
    lines += [f"# Report: {escape_text(results.name)}", ""]
    lines.append(
        f"Results folder {escape_text(results.path.name)}: {len(all_runs)} runs, "
        f"{len(all_runs) - failed} ok, {failed} failed"
        + (" (failed runs included)." if report.include_failed and failed else ".")
    )
    for column in ("version", "config_hash"):
        if column in all_runs.columns:
            values = ", ".join(sorted(all_runs[column].dropna().astype(str).unique()))
            text = escape_text(values or "–")
            lines.append(f"{column.replace('_', ' ').capitalize()}: {text}.")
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


def write_summary(report: ReportContext) -> None:
    """Table of every summary metric per parameter point; ``summary.csv``."""
    metrics = summary_metric_columns(report.runs)
    if not metrics:
        return
    keys = list(report.results.sweep_keys)
    tables = []
    for metric in metrics:
        summary = summarize(
            report.applicable(metric), metric, keys, level=report.level, interval="auto"
        )
        tables.append(summary.assign(metric=metric))
    long = pd.concat(tables, ignore_index=True)
    csv = report.out_dir / "summary.csv"
    long[["metric", *keys, "n", "n_missing", "mean", "std", "sem", "ci_low", "ci_high"]].to_csv(
        csv, index=False
    )
    report.written.append(csv)
    wide = wide_summary(report.runs, long, metrics, keys)
    report.lines += [
        "## Summary metrics",
        "",
        f"Mean over runs per parameter point, with the {report.ci_text} in brackets; "
        "`runs` counts the analysed runs. A metric is averaged over the runs it applies "
        "to (n/a: to none at that point); a time to a condition only over the runs that "
        "reached it, with their count (`reached k/n`). "
        f"Fixed: {fixed_text(report)}. All values in [{csv.name}]({csv.name}).",
        "",
        markdown_table(wide),
        "",
    ]


def write_series(report: ReportContext) -> None:
    """Each metric time series against time with bands; ``series_<metric>.*``."""
    series_metrics = report.results.metrics
    series_metrics = series_metrics[series_metrics["run_id"].isin(report.runs["run_id"])]
    names = sorted(series_metrics.loc[series_metrics["value"].notna(), "metric"].unique())
    if not names:
        return
    keys = report.varying
    report.lines += ["## Metrics over time", ""]
    for name in names:
        summary = summarize_series(
            series_metrics,
            report.runs,
            name,
            keys,
            level=report.level,
            include_failed=True,
            interval="auto",
        )
        csv = report.out_dir / f"series_{slug(name)}.csv"
        summary.to_csv(csv, index=False)
        shown, note = thin(summary, keys, report.max_lines)
        png = figures.plot_series(
            shown, report.out_dir / f"series_{slug(name)}.png", metric=name, by=keys
        )
        report.written += [png, csv]
        caption = (
            f"{escape_text(axis_label(name))} against time (steps); lines: mean over runs "
            + (f"of each point of {escape_text(', '.join(keys))} " if keys else "")
            + f"({n_text(summary)}), bands: {band_text(report, name, series_metrics)}. {note}"
            f"Fixed: {fixed_text(report)}."
        )
        # The summary is sorted by the keys, then time: the last row of each point.
        last = summary.groupby(keys, dropna=False).tail(1) if keys else summary.tail(1)
        last = last[[*keys, "time", "n", "mean", "ci_low", "ci_high"]]
        report.lines += [
            f"### {escape_text(name)}",
            "",
            f"![{escape_text(name)} against time]({png.name})",
            "",
            f"*{sentence(caption)}*",
            "",
            f"At the last sample (all samples in [{csv.name}]({csv.name})):",
            "",
            markdown_table(last, [*keys, "time (steps)", "runs", "mean", "ci low", "ci high"]),
            "",
        ]


def write_resilience(report: ReportContext) -> None:
    """Summary metrics against ``channel.p_loss`` and the first significant loss."""
    if LOSS_KEY not in report.varying:
        return
    if not pd.api.types.is_numeric_dtype(report.runs[LOSS_KEY]):
        return
    metrics = report.drawn(summary_metric_columns(report.runs, exclude=GROUND_TRUTH_COLUMNS))
    if not metrics:
        return
    hue = [key for key in report.varying if key != LOSS_KEY]
    losses = np.sort(report.runs[LOSS_KEY].dropna().unique())
    baseline = 0.0 if np.isclose(losses, 0.0).any() else float(losses[0])
    report.lines += [
        "## Resilience to signal loss",
        "",
        "Each summary metric against the loss probability p_loss, one line per "
        + (f"value of {', '.join(map(escape_text, hue))}" if hue else "experiment")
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
            stem=f"resilience_{slug(metric)}",
            x_text="signal loss probability p_loss",
            x_alt="p_loss",
        )
        if not plotted:
            continue
        first = first_significant_difference(
            report.applicable(metric), metric, x=LOSS_KEY, baseline=baseline, by=hue
        )
        differences.append(first.assign(metric=metric))
    if not differences:
        report.lines += [no_curve_text(hue, "p_loss"), ""]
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


def write_size_surface(report: ReportContext) -> None:
    """Size-estimation error over (N, tp_max) as a heat map (paper figure 9)."""
    if DEVIATION not in report.runs.columns or report.runs[DEVIATION].isna().all():
        return
    swept = [key for key in (SIZE_KEY, TIMER_KEY) if key in report.varying]
    if len(swept) == 1:
        _write_size_curve(report, swept[0])
    if len(swept) != 2:
        return
    others = [key for key in report.varying if key not in (SIZE_KEY, TIMER_KEY)]
    summary = summarize(
        report.runs, DEVIATION, [*others, SIZE_KEY, TIMER_KEY], level=report.level, interval="auto"
    )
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
    for key, frame in group_frames(summary, others):
        held = dict(zip(others, key, strict=True))
        pivot = frame.pivot_table(index=SIZE_KEY, columns=TIMER_KEY, values="mean", dropna=False)
        suffix = "_".join(slug(f"{k}-{format_value(v)}") for k, v in zip(others, key, strict=True))
        png = figures.plot_heatmap(
            pivot,
            report.out_dir / f"size_deviation{'_' + suffix if suffix else ''}.png",
            value_label=axis_label(DEVIATION),
            title="deviation of N_est from N" + (f" ({_plain_list(held)})" if held else ""),
            limit=limit,
        )
        report.written.append(png)
        caption = (
            f"Mean deviation of N_est from N (%) per (N, tp_max) over runs "
            f"({n_text(frame)}). "
            + (f"Held at {parameter_list(held)}. " if held else "")
            + f"Fixed: {fixed_text(report)}."
        )
        table = pivot.reset_index()
        headers = ["N (rows) / tp_max (steps)", *(format_value(v) for v in pivot.columns)]
        report.lines += [
            f"![deviation of N_est from N]({png.name})",
            "",
            f"*{sentence(caption)}*",
            "",
            markdown_table(table, headers),
            "",
        ]


def _write_size_curve(report: ReportContext, x: str) -> None:
    """The size-estimation error against N or tp_max when only one of them is swept."""
    hue = [key for key in report.varying if key != x]
    summary = summarize(report.runs, DEVIATION, [*hue, x], level=report.level, interval="auto")
    shown, note = thin(summary, hue, report.max_lines)
    png = figures.plot_against(
        shown,
        report.out_dir / f"size_deviation_vs_{slug(x)}.png",
        x=x,
        metric=DEVIATION,
        by=hue,
        title="deviation of N_est from N",
    )
    report.written.append(png)
    caption = (
        "Percentage deviation 100·(N_est − N)/N of `n_est_mean` against "
        f"{escape_text(axis_label(x))}; "
        f"points: mean over runs ({n_text(summary)}), bars: "
        f"{report.metric_ci_text(DEVIATION)}. {note}"
        f"Fixed: {fixed_text(report)}."
    )
    report.lines += [
        "## Size estimation error",
        "",
        f"![deviation of N_est from N against {escape_text(x)}]({png.name})",
        "",
        f"*{caption}*",
        "",
    ]


def write_convergence(report: ReportContext) -> None:
    """Convergence times (``time_to_*``) against each other swept parameter."""
    metrics = report.drawn(
        [m for m in summary_metric_columns(report.runs) if m.startswith("time_to_")]
    )
    xs = [key for key in report.varying if key != LOSS_KEY]
    if not metrics or not xs:
        return
    report.lines += [
        "## Convergence times",
        "",
        "Mean time to converge against each swept parameter"
        + (" (against p_loss see the resilience section)" if LOSS_KEY in report.varying else "")
        + ". Only the runs of primitives a time applies to count; of those, the runs that "
        "never reached the condition have no time and are left out of the mean; the "
        "captions count them.",
        "",
    ]
    plotted = False
    for metric in metrics:
        for x in xs:
            plotted |= _write_curve(
                report,
                metric,
                x,
                [key for key in report.varying if key != x],
                stem=f"convergence_{slug(metric)}_vs_{slug(x)}",
                x_text=axis_label(x),
                x_alt=x,
            )
    if not plotted:
        report.lines += [no_curve_text(report.varying, "any swept key"), ""]


def _write_curve(
    report: ReportContext,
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
    image's alt text. Returns False, adding nothing, when no line has a value at two
    values of ``x`` (:func:`has_curve`).
    """
    runs = report.applicable(metric)
    summary = summarize(runs, metric, [*hue, x], level=report.level, interval="auto")
    if not has_curve(summary, x, hue):
        return False
    shown, note = thin(summary, hue, report.max_lines)
    png = figures.plot_against(shown, report.out_dir / f"{stem}.png", x=x, metric=metric, by=hue)
    report.written.append(png)
    caption = (
        f"{escape_text(axis_label(metric))} against {escape_text(x_text)}; points: mean over runs "
        f"({n_text(summary)}), bars: {report.metric_ci_text(metric, runs[metric])}. "
        f"{missing_text(report, summary, metric)}"
        f"{note}Fixed: {fixed_text(report)}."
    )
    report.lines += [
        f"![{escape_text(metric)} against {escape_text(x_alt)}]({png.name})",
        "",
        f"*{sentence(caption)}*",
        "",
    ]
    return True


#: The sections after the header, in the order they appear in the report.
SECTIONS = (
    write_summary,
    write_outcomes,
    write_series,
    write_resilience,
    write_size_surface,
    write_convergence,
    write_energy,
)


def _plain_list(parameters: dict[str, object]) -> str:
    """``name=value`` pairs for a figure's title (plain text, not Markdown)."""
    return ", ".join(f"{name}={format_value(value)}" for name, value in parameters.items())
