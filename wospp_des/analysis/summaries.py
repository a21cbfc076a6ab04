"""Summaries of result tables: mean, spread and confidence interval per parameter point.

See :mod:`wospp_des.analysis.selection` for the conventions (failed runs, missing
values, groups, intervals).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from wospp_des.analysis.outcomes import bootstrap_mean_interval, interval_method
from wospp_des.analysis.selection import (
    check_columns,
    check_level,
    check_numeric,
    group_frames,
    grouping_keys,
    ok_runs,
    select_series,
    sorted_frame,
)
from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import METRICS_COLUMNS

__all__ = [
    "INTERVALS",
    "SUMMARY_COLUMNS",
    "final_values",
    "percent_deviation",
    "summarize",
    "summarize_series",
]

#: Statistic columns of :func:`summarize` and :func:`summarize_series`, after the keys.
SUMMARY_COLUMNS: tuple[str, ...] = (
    "n",
    "n_missing",
    "mean",
    "std",
    "sem",
    "ci_low",
    "ci_high",
)

#: Interval kinds of :func:`summarize` and :func:`summarize_series`.
INTERVALS: tuple[str, ...] = ("t", "bootstrap", "auto")


def summarize(
    runs: pd.DataFrame,
    metric: str,
    by: Sequence[str] | str | None = None,
    *,
    level: float = 0.95,
    include_failed: bool = False,
    interval: str = "t",
) -> pd.DataFrame:
    """Mean, spread and confidence interval of a summary metric per parameter point.

    Failed runs are ignored unless ``include_failed``; missing metric values are left
    out and counted in ``n_missing``.

    Parameters
    ----------
    runs
        The ``runs`` table (one row per run).
    metric
        The summary-metric column, for instance ``"n_est_mean"``.
    by
        Columns identifying a parameter point, for instance ``["channel.p_loss"]``.
    level
        Confidence level of the interval, in (0, 1).
    include_failed
        Keep runs whose status is not ``"ok"``.
    interval
        ``"t"`` (Student t, the default), ``"bootstrap"`` (percentile bootstrap of the
        mean, within the range of the values) or ``"auto"`` (the one
        :func:`~wospp_des.analysis.outcomes.interval_method` picks for the metric: the
        bootstrap for metrics bounded below by 0, t for signed ones).

    Returns
    -------
    pandas.DataFrame
        One row per group, sorted by ``by``: the ``by`` columns, then ``n`` (values
        used), ``n_missing``, ``mean``, ``std`` (sample, ddof 1), ``sem``, ``ci_low`` and
        ``ci_high``. With fewer than two values ``std``, ``sem`` and the interval are NaN.

    Raises
    ------
    ConfigError
        If ``metric`` or a ``by`` column is not in ``runs``, or ``level`` is not in (0, 1).
    """
    keys = grouping_keys(by)
    check_level(level)
    check_columns(runs, [metric, *keys], "runs")
    check_numeric(runs, metric, "runs")
    table = ok_runs(runs, include_failed)
    method = _interval(interval, metric, table[metric])
    return _summarize_values(table, metric, keys, level, method)


def summarize_series(
    metrics: pd.DataFrame,
    runs: pd.DataFrame,
    metric: str,
    by: Sequence[str] | str | None = None,
    *,
    level: float = 0.95,
    include_failed: bool = False,
    interval: str = "t",
) -> pd.DataFrame:
    """Mean, spread and confidence interval of a metric time series per point and time.

    Series values are grouped by exact sample time, so runs should share a sampling grid
    (``output.sample_every``). Metric rows whose ``run_id`` is not in ``runs`` are
    dropped; failed runs are ignored unless ``include_failed``.

    Parameters
    ----------
    metrics
        The long ``metrics`` table: ``run_id, time, metric, value``.
    runs
        The ``runs`` table, supplying the ``by`` columns and the run status.
    metric
        The metric name in ``metrics["metric"]``, for instance ``"n_est"``.
    by
        Columns of ``runs`` identifying a parameter point.
    level
        Confidence level of the interval, in (0, 1).
    include_failed
        Keep runs whose status is not ``"ok"``.
    interval
        ``"t"`` (Student t, the default), ``"bootstrap"`` (percentile bootstrap of the
        mean, within the range of the values) or ``"auto"`` (the one
        :func:`~wospp_des.analysis.outcomes.interval_method` picks for the metric: the
        bootstrap for metrics bounded below by 0, t for signed ones).

    Returns
    -------
    pandas.DataFrame
        One row per (group, time), sorted: the ``by`` columns, ``time``, then the
        columns of :func:`summarize`.

    Raises
    ------
    ConfigError
        If a required column is missing or ``level`` is not in (0, 1).
    """
    keys = grouping_keys(by)
    check_level(level)
    check_columns(metrics, METRICS_COLUMNS, "metrics")
    check_columns(runs, ["run_id", *keys], "runs")
    if "time" in keys:
        raise ConfigError("'time' cannot be a grouping column of summarize_series")
    selected = ok_runs(runs, include_failed)[["run_id", *keys]]
    series = metrics.loc[metrics["metric"] == metric, ["run_id", "time", "value"]]
    joined = series.merge(selected, on="run_id", how="inner")
    method = _interval(interval, metric, joined["value"])
    return _summarize_values(joined, "value", [*keys, "time"], level, method)


def final_values(
    metrics: pd.DataFrame,
    metric: str,
    *,
    runs: pd.DataFrame | None = None,
    include_failed: bool = False,
) -> pd.DataFrame:
    """The last recorded value of a metric time series in each run.

    Missing values are skipped, so the result is the value at the latest time that has
    one. When ``runs`` is given, only its runs are kept, and failed ones are ignored
    unless ``include_failed``.

    Parameters
    ----------
    metrics
        The long ``metrics`` table.
    metric
        The metric name.
    runs
        Optional ``runs`` table used to select runs by status.
    include_failed
        Keep runs whose status is not ``"ok"`` (only with ``runs``).

    Returns
    -------
    pandas.DataFrame
        Columns ``run_id``, ``time`` (of the last value) and ``value``, one row per run
        with at least one value, sorted by ``run_id``.
    """
    check_columns(metrics, METRICS_COLUMNS, "metrics")
    series = select_series(metrics, metric, runs, include_failed)
    series = series.dropna(subset=["value"]).sort_values(["run_id", "time"], kind="stable")
    last = series.groupby("run_id", sort=True).tail(1)
    return last[["run_id", "time", "value"]].sort_values("run_id").reset_index(drop=True)


def percent_deviation(
    runs: pd.DataFrame, estimate: str = "n_est_mean", truth: str = "n_true"
) -> pd.Series:
    """Percentage deviation of an estimate from the truth, per run: ``100·(est − true)/true``.

    Figure 9 of the paper plots this for the swarm-size estimate (negative values mean
    the swarm underestimates its size).

    Parameters
    ----------
    runs
        The ``runs`` table.
    estimate
        The estimate column.
    truth
        The ground-truth column (zero gives NaN).

    Returns
    -------
    pandas.Series
        Deviation in percent, aligned with ``runs``, named ``"<estimate>_deviation_pct"``
        with a trailing ``_mean`` of ``estimate`` dropped (``n_est_deviation_pct``).

    Raises
    ------
    ConfigError
        If a column is missing.
    """
    check_columns(runs, [estimate, truth], "runs")
    true_values = runs[truth].astype(float).replace(0.0, np.nan)
    deviation = 100.0 * (runs[estimate].astype(float) - true_values) / true_values
    return deviation.rename(f"{estimate.removesuffix('_mean')}_deviation_pct")


def _interval(interval: str, metric: str, values: pd.Series) -> str:
    if interval not in INTERVALS:
        raise ConfigError(f"interval must be one of {', '.join(INTERVALS)}, got {interval!r}")
    if interval == "auto":
        return interval_method(metric, values.to_numpy(dtype=float))
    return interval


def _summarize_values(
    table: pd.DataFrame, column: str, keys: list[str], level: float, method: str = "t"
) -> pd.DataFrame:
    rows = []
    for key, frame in group_frames(table, keys):
        values = frame[column].to_numpy(dtype=float)
        present = values[~np.isnan(values)]
        rows.append((*key, *_describe(present, values.size - present.size, level, method)))
    return sorted_frame(rows, [*keys, *SUMMARY_COLUMNS], keys)


def _describe(values: np.ndarray, n_missing: int, level: float, method: str = "t") -> tuple:
    from scipy import stats as sps

    n = values.size
    mean = float(values.mean()) if n else math.nan
    if n < 2:
        return (n, n_missing, mean, math.nan, math.nan, math.nan, math.nan)
    std = float(values.std(ddof=1))
    sem = std / math.sqrt(n)
    if method == "bootstrap":
        low, high = bootstrap_mean_interval(values, level)
        return (n, n_missing, mean, std, sem, low, high)
    half_width = float(sps.t.ppf(0.5 + level / 2.0, n - 1)) * sem
    return (n, n_missing, mean, std, sem, mean - half_width, mean + half_width)
