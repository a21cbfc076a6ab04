"""Analysis of result tables: loading, statistics, figures and reports.

Importing this package does not import matplotlib; figures and reports import it when
they draw. Typical use::

    from wospp_des.analysis import load_results, summarize, write_report

    results = load_results("results/resilience-size")
    table = summarize(results.runs, "n_est_mean", by=results.sweep_keys)
    write_report("results/resilience-size", "results/resilience-size/report")

=================================  ==========================================================
:func:`load_results`               read a results directory into :class:`Results`
:func:`summarize`                  mean, std, sem, CI of a summary metric per parameter point
:func:`summarize_series`           the same per parameter point and time, for time series
:func:`final_values`               last value of a metric time series per run
:func:`convergence_time`           first time a series enters (and stays in) a band
:func:`convergence_times`          :func:`convergence_time` for every run
:func:`compare`                    difference of means with a Welch CI and p-value
:func:`first_significant_difference`  smallest x (e.g. p_loss) where a metric changes
:func:`percent_deviation`          100·(estimate − truth)/truth per run
:func:`write_report`               ``report.md`` with PNG figures and CSV tables
=================================  ==========================================================

Statistics ignore runs whose ``status`` is not ``"ok"`` unless ``include_failed=True``.
"""

from wospp_des.analysis.convergence import convergence_time, convergence_times
from wospp_des.analysis.load import Results, fixed_parameters, infer_sweep_keys, load_results
from wospp_des.analysis.report import write_report
from wospp_des.analysis.selection import ok_runs
from wospp_des.analysis.significance import compare, first_significant_difference
from wospp_des.analysis.summaries import (
    final_values,
    percent_deviation,
    summarize,
    summarize_series,
)

__all__ = [
    "Results",
    "compare",
    "convergence_time",
    "convergence_times",
    "final_values",
    "first_significant_difference",
    "fixed_parameters",
    "infer_sweep_keys",
    "load_results",
    "ok_runs",
    "percent_deviation",
    "summarize",
    "summarize_series",
    "write_report",
]
