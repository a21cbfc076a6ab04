"""A Markdown report with figures for one results directory.

:func:`write_report` reads a results directory (see :mod:`wospp_des.analysis.load`),
chooses figures from the columns present and writes PNG files, CSV tables and
``report.md`` into an output folder:

* summary metrics per parameter point (table, ``summary.csv``);
* the success rate of each boolean outcome column (``leader_found``, ``synced``) per
  parameter point with its Wilson score interval (table, ``outcome_<column>.csv``),
  drawn against ``channel.p_loss`` or the last swept numeric key;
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

A metric is summarised over the runs it applies to: in a sweep mixing primitives, the
runs of a primitive that does not report it are left out (not applicable), and a
``time_to_*`` is averaged over the runs that reached its condition, with the count of
those that never did (see :mod:`wospp_des.analysis.outcomes` for the rule). Intervals
respect a metric's bounds: Wilson for rates, a percentile bootstrap with a fixed seed
for metrics that cannot be negative (times, counts, estimates), Student t for signed
ones (deviations in %).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from wospp_des.analysis.load import load_results
from wospp_des.analysis.report_html import write_html_report
from wospp_des.analysis.report_sections import (
    DEVIATION,
    SECTIONS,
    SIZE_KEY,
    ReportContext,
    write_header,
)
from wospp_des.analysis.selection import ok_runs
from wospp_des.analysis.summaries import percent_deviation
from wospp_des.errors import ConfigError

__all__ = ["write_report"]


def write_report(
    results_dir: str | Path,
    out_dir: str | Path,
    *,
    level: float = 0.95,
    include_failed: bool = False,
    max_lines: int = 12,
    html: bool = False,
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
    html
        Also write ``report.html``: the same report as one self-contained file, with
        the figures and CSV tables embedded
        (:func:`~wospp_des.analysis.report_html.write_html_report`).

    Returns
    -------
    list of pathlib.Path
        The files written: figures and CSV tables in the order they appear in the
        report, then ``report.md`` (then ``report.html`` with ``html``).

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
    report = ReportContext(results, runs, out, level, include_failed, max(1, max_lines))
    write_header(report)
    if runs.empty:
        report.lines += ["", "No runs to analyse: no run has status ok.", ""]
    else:
        for section in SECTIONS:
            section(report)
    path = out / "report.md"
    path.write_text("\n".join(report.lines).rstrip() + "\n", encoding="utf-8")
    if html:
        return [*report.written, path, write_html_report(path, files=report.written)]
    return [*report.written, path]


def _with_derived_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """Add ``n_est_deviation_pct`` when the size estimate and the true size are present."""
    if "n_est_mean" not in runs.columns or DEVIATION in runs.columns:
        return runs
    truth = "n_true" if "n_true" in runs.columns else SIZE_KEY
    if truth not in runs.columns or not pd.api.types.is_numeric_dtype(runs[truth]):
        return runs
    return runs.assign(**{DEVIATION: percent_deviation(runs, "n_est_mean", truth)})
