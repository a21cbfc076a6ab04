"""Statistics over result tables: pure functions, pandas in, pandas out.

Conventions shared by every function here:

* Runs whose ``status`` is not ``"ok"`` are ignored by default; pass
  ``include_failed=True`` to keep them. Tables without a ``status`` column are used as is.
* Missing values of a metric (for instance ``time_to_sync`` of a run that never
  synchronised) are left out of means, spreads and tests, and counted in ``n_missing``.
* ``by`` names the columns that identify a parameter point (usually the swept keys);
  ``None`` or an empty list means one group for the whole table. Groups keep missing
  key values as a group of their own.
* Confidence intervals are two-sided Student t intervals at ``level`` (default 0.95).

SciPy is imported inside the functions that need it, to keep ``import wospp_des.analysis``
light.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pandas as pd

from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import METRICS_COLUMNS

__all__ = [
    "compare",
    "convergence_time",
    "convergence_times",
    "final_values",
    "first_significant_difference",
    "ok_runs",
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


def ok_runs(runs: pd.DataFrame, include_failed: bool = False) -> pd.DataFrame:
    """Return the runs to analyse: those with ``status == "ok"`` unless told otherwise.

    Parameters
    ----------
    runs
        The ``runs`` table.
    include_failed
        Keep runs whose status is not ``"ok"``.

    Returns
    -------
    pandas.DataFrame
        The selected rows (all rows when ``include_failed`` or when there is no
        ``status`` column).
    """
    if include_failed or "status" not in runs.columns:
        return runs
    return runs[runs["status"] == "ok"]


def summarize(
    runs: pd.DataFrame,
    metric: str,
    by: Sequence[str] | str | None = None,
    *,
    level: float = 0.95,
    include_failed: bool = False,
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
    keys = _keys(by)
    _check_level(level)
    _check_columns(runs, [metric, *keys], "runs")
    _check_numeric(runs, metric, "runs")
    table = ok_runs(runs, include_failed)
    return _summarize_values(table, metric, keys, level)


def summarize_series(
    metrics: pd.DataFrame,
    runs: pd.DataFrame,
    metric: str,
    by: Sequence[str] | str | None = None,
    *,
    level: float = 0.95,
    include_failed: bool = False,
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
    keys = _keys(by)
    _check_level(level)
    _check_columns(metrics, METRICS_COLUMNS, "metrics")
    _check_columns(runs, ["run_id", *keys], "runs")
    if "time" in keys:
        raise ConfigError("'time' cannot be a grouping column of summarize_series")
    selected = ok_runs(runs, include_failed)[["run_id", *keys]]
    series = metrics.loc[metrics["metric"] == metric, ["run_id", "time", "value"]]
    joined = series.merge(selected, on="run_id", how="inner")
    return _summarize_values(joined, "value", [*keys, "time"], level)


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
    _check_columns(metrics, METRICS_COLUMNS, "metrics")
    series = _select_series(metrics, metric, runs, include_failed)
    series = series.dropna(subset=["value"]).sort_values(["run_id", "time"], kind="stable")
    last = series.groupby("run_id", sort=True).tail(1)
    return last[["run_id", "time", "value"]].sort_values("run_id").reset_index(drop=True)


def convergence_time(
    series: pd.Series,
    band: tuple[float, float] | None = None,
    *,
    tol: float | None = None,
    rtol: float | None = None,
    stay: bool = True,
) -> float:
    """First time a series enters a band of values (and, by default, stays in it).

    Give exactly one of ``band`` (absolute bounds), ``tol`` (the band ``final ± tol``) or
    ``rtol`` (the band ``final ± rtol·|final|``), where ``final`` is the last value.
    Missing values are dropped first. Note that a band around the final value always
    contains the last sample, so with ``tol`` or ``rtol`` the answer exists whenever the
    series is not empty; it shows that the series settled only if it comes well before
    the horizon.

    Parameters
    ----------
    series
        Values indexed by time (steps); sorted by time here.
    band
        ``(low, high)``, inclusive.
    tol
        Absolute half-width of a band around the final value.
    rtol
        Relative half-width of a band around the final value.
    stay
        If True, the time after which every later value is inside the band; if False,
        the first time any value is inside the band.

    Returns
    -------
    float
        The convergence time, or NaN if the series never (or, with ``stay``, never for
        good) enters the band, or is empty.

    Raises
    ------
    ConfigError
        If not exactly one of ``band``, ``tol``, ``rtol`` is given, or a band is empty.
    """
    values = series.dropna().sort_index(kind="stable")
    low, high = _band_bounds(band, tol, rtol, values)
    if values.empty:
        return math.nan
    inside = ((values >= low) & (values <= high)).to_numpy()
    times = values.index.to_numpy()
    if not stay:
        return float(times[np.argmax(inside)]) if inside.any() else math.nan
    if not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside)
    first_for_good = 0 if outside.size == 0 else outside[-1] + 1
    return float(times[first_for_good])


def convergence_times(
    metrics: pd.DataFrame,
    metric: str,
    band: tuple[float, float] | None = None,
    *,
    tol: float | None = None,
    rtol: float | None = None,
    stay: bool = True,
    runs: pd.DataFrame | None = None,
    include_failed: bool = False,
) -> pd.DataFrame:
    """:func:`convergence_time` of a metric time series, for every run.

    When ``runs`` is given, only its runs are kept, and failed ones are ignored unless
    ``include_failed``. Merge the result with ``runs`` on ``run_id`` to get parameters.

    Parameters
    ----------
    metrics
        The long ``metrics`` table.
    metric
        The metric name, for instance ``"dphi_max"``.
    band, tol, rtol, stay
        As in :func:`convergence_time`; ``tol`` and ``rtol`` refer to each run's own
        final value.
    runs
        Optional ``runs`` table used to select runs by status.
    include_failed
        Keep runs whose status is not ``"ok"`` (only with ``runs``).

    Returns
    -------
    pandas.DataFrame
        Columns ``run_id`` and ``convergence_time`` (NaN where the run never converged),
        one row per run that has the metric, sorted by ``run_id``.
    """
    _check_columns(metrics, METRICS_COLUMNS, "metrics")
    _band_bounds(band, tol, rtol, pd.Series([0.0]))  # validate the arguments up front
    series = _select_series(metrics, metric, runs, include_failed)
    rows = []
    for run_id, group in series.groupby("run_id", sort=True):
        values = pd.Series(group["value"].to_numpy(), index=group["time"].to_numpy())
        time = convergence_time(values, band, tol=tol, rtol=rtol, stay=stay)
        rows.append((run_id, time))
    return pd.DataFrame(rows, columns=["run_id", "convergence_time"]).astype(
        {"convergence_time": float}
    )


def compare(
    a: pd.DataFrame,
    b: pd.DataFrame,
    metric: str,
    by: Sequence[str] | str | None = None,
    *,
    level: float = 0.95,
    include_failed: bool = False,
) -> pd.DataFrame:
    """Difference of means of a summary metric between two sets of runs (Welch).

    For each group present in both ``a`` and ``b``: ``diff = mean_a - mean_b`` with a
    Welch–Satterthwaite confidence interval and the two-sided Welch t-test p-value.
    Failed runs are ignored unless ``include_failed``; missing values are left out. When
    both samples have zero variance the difference is exact: the interval is
    ``[diff, diff]`` and the p-value 0 (means differ) or 1 (means equal). With fewer than
    two values on either side the interval, statistic and p-value are NaN.

    Parameters
    ----------
    a, b
        Two ``runs`` tables (for instance two results directories, or two subsets).
    metric
        The summary-metric column.
    by
        Columns identifying a parameter point, matched between ``a`` and ``b``.
    level
        Confidence level of the interval, in (0, 1).
    include_failed
        Keep runs whose status is not ``"ok"``.

    Returns
    -------
    pandas.DataFrame
        One row per common group: the ``by`` columns, ``n_a``, ``mean_a``, ``std_a``,
        ``n_b``, ``mean_b``, ``std_b``, ``diff``, ``ci_low``, ``ci_high``, ``df``
        (Welch–Satterthwaite degrees of freedom), ``t`` and ``p_value``.

    Raises
    ------
    ConfigError
        If a required column is missing or ``level`` is not in (0, 1).
    """
    keys = _keys(by)
    _check_level(level)
    _check_columns(a, [metric, *keys], "a")
    _check_columns(b, [metric, *keys], "b")
    _check_numeric(a, metric, "a")
    _check_numeric(b, metric, "b")
    groups_a = dict(_groups(ok_runs(a, include_failed), metric, keys))
    groups_b = dict(_groups(ok_runs(b, include_failed), metric, keys))
    rows = []
    for key, values_a in groups_a.items():
        if key not in groups_b:
            continue
        values_b = groups_b[key]
        rows.append((*key, *_welch(values_a, values_b, level)))
    columns = [*keys, "n_a", "mean_a", "std_a", "n_b", "mean_b", "std_b"]
    columns += ["diff", "ci_low", "ci_high", "df", "t", "p_value"]
    return _sorted_frame(rows, columns, keys)


def first_significant_difference(
    runs: pd.DataFrame,
    metric: str,
    x: str = "channel.p_loss",
    baseline: float = 0.0,
    by: Sequence[str] | str | None = None,
    *,
    alpha: float = 0.05,
    test: Literal["welch", "mannwhitney"] = "welch",
    correction: Literal["none", "bonferroni"] = "none",
    include_failed: bool = False,
) -> pd.DataFrame:
    """Smallest value of ``x`` at which a metric differs significantly from its baseline.

    This answers the resilience question "from which signal loss on does the primitive
    behave differently?". Within each group of ``by`` (for instance per topology), the
    runs at every ``x`` value other than ``baseline`` are tested against the runs at
    ``baseline`` (matched with :func:`numpy.isclose`), in increasing order of ``x``,
    and the first ``x`` with p-value below ``alpha`` is reported. It is the first such
    value, not one after which every value differs: a non-monotonic metric may return to
    the baseline later. Failed runs are ignored unless ``include_failed``; missing
    metric values are left out.

    Tests (both two-sided, on independent samples):

    ``"welch"`` (default)
        Welch's unequal-variance t-test (:func:`scipy.stats.ttest_ind` with
        ``equal_var=False``). When both samples have zero variance, the difference is
        exact and counts as significant if the means differ.
    ``"mannwhitney"``
        The Mann–Whitney U test (:func:`scipy.stats.mannwhitneyu`), robust to outliers
        and skew (for instance convergence times); with few replicates its smallest
        attainable p-value may exceed ``alpha``.

    Parameters
    ----------
    runs
        The ``runs`` table.
    metric
        The summary-metric column.
    x
        The swept column to scan, usually ``"channel.p_loss"``.
    baseline
        The value of ``x`` to compare against.
    by
        Columns identifying the groups (must not include ``x``).
    alpha
        Significance level, in (0, 1).
    test
        ``"welch"`` or ``"mannwhitney"``.
    correction
        ``"bonferroni"`` divides ``alpha`` by the number of ``x`` values tested in the
        group; ``"none"`` (default) tests each at ``alpha``.
    include_failed
        Keep runs whose status is not ``"ok"``.

    Returns
    -------
    pandas.DataFrame
        One row per group: the ``by`` columns, ``n_baseline`` (baseline values used),
        ``n_tested`` (``x`` values tested), ``x_first`` (NaN if no value differs or the
        group has no baseline runs), ``mean_baseline``, ``mean_at_first``, ``p_value`` at
        ``x_first`` and ``test``.

    Raises
    ------
    ConfigError
        If a column is missing, ``x`` is in ``by``, ``x`` is not numeric, or ``alpha``,
        ``test`` or ``correction`` is invalid.
    """
    keys = _keys(by)
    _check_columns(runs, [metric, x, *keys], "runs")
    _check_numeric(runs, metric, "runs")
    if x in keys:
        raise ConfigError(f"x column {x!r} must not be one of the grouping columns {keys}")
    if not 0.0 < alpha < 1.0:
        raise ConfigError(f"alpha must be in (0, 1), got {alpha!r}")
    if test not in ("welch", "mannwhitney"):
        raise ConfigError(f"test must be 'welch' or 'mannwhitney', got {test!r}")
    if correction not in ("none", "bonferroni"):
        raise ConfigError(f"correction must be 'none' or 'bonferroni', got {correction!r}")
    if not pd.api.types.is_numeric_dtype(runs[x]):
        raise ConfigError(f"x column {x!r} must be numeric, got dtype {runs[x].dtype}")
    table = ok_runs(runs, include_failed)
    table = table[table[metric].notna() & table[x].notna()]
    rows = []
    for key, group in _group_frames(table, keys):
        at_baseline = np.isclose(group[x].to_numpy(dtype=float), baseline)
        reference = group.loc[at_baseline, metric].to_numpy(dtype=float)
        others = group.loc[~at_baseline]
        x_values = sorted(others[x].unique())
        threshold = alpha / len(x_values) if correction == "bonferroni" and x_values else alpha
        first, mean_first, p_first = math.nan, math.nan, math.nan
        if reference.size > 0:
            for value in x_values:
                sample = others.loc[others[x] == value, metric].to_numpy(dtype=float)
                p_value = _p_value(sample, reference, test)
                if p_value < threshold:
                    first, mean_first, p_first = float(value), float(sample.mean()), p_value
                    break
        mean_reference = float(reference.mean()) if reference.size else math.nan
        rows.append(
            (*key, reference.size, len(x_values), first, mean_reference, mean_first, p_first, test)
        )
    columns = [*keys, "n_baseline", "n_tested", "x_first", "mean_baseline", "mean_at_first"]
    columns += ["p_value", "test"]
    return _sorted_frame(rows, columns, keys)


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
    _check_columns(runs, [estimate, truth], "runs")
    true_values = runs[truth].astype(float).replace(0.0, np.nan)
    deviation = 100.0 * (runs[estimate].astype(float) - true_values) / true_values
    return deviation.rename(f"{estimate.removesuffix('_mean')}_deviation_pct")


# --- helpers -------------------------------------------------------------------------


def _keys(by: Sequence[str] | str | None) -> list[str]:
    if by is None:
        return []
    if isinstance(by, str):
        return [by]
    return list(by)


def _check_level(level: float) -> None:
    if not 0.0 < level < 1.0:
        raise ConfigError(f"confidence level must be in (0, 1), got {level!r}")


def _check_columns(table: pd.DataFrame, columns: Sequence[str], name: str) -> None:
    missing = [column for column in columns if column not in table.columns]
    if missing:
        raise ConfigError(f"{name} table has no column(s) {', '.join(map(repr, missing))}")


def _check_numeric(table: pd.DataFrame, column: str, name: str) -> None:
    if not pd.api.types.is_numeric_dtype(table[column]):
        raise ConfigError(
            f"{name} column {column!r} must be numeric, got dtype {table[column].dtype}"
        )


def _band_bounds(
    band: tuple[float, float] | None,
    tol: float | None,
    rtol: float | None,
    values: pd.Series,
) -> tuple[float, float]:
    given = sum(option is not None for option in (band, tol, rtol))
    if given != 1:
        raise ConfigError("give exactly one of band, tol or rtol")
    if band is not None:
        low, high = float(band[0]), float(band[1])
        if low > high:
            raise ConfigError(f"band must be (low, high) with low <= high, got {band!r}")
        return low, high
    if values.empty:
        return math.nan, math.nan
    final = float(values.iloc[-1])
    half_width = float(tol) if tol is not None else float(rtol) * abs(final)  # type: ignore[arg-type]
    if half_width < 0:
        raise ConfigError("tol and rtol must be non-negative")
    return final - half_width, final + half_width


def _select_series(
    metrics: pd.DataFrame, metric: str, runs: pd.DataFrame | None, include_failed: bool
) -> pd.DataFrame:
    series = metrics.loc[metrics["metric"] == metric, ["run_id", "time", "value"]]
    if runs is None:
        return series
    _check_columns(runs, ["run_id"], "runs")
    kept = ok_runs(runs, include_failed)["run_id"]
    return series[series["run_id"].isin(kept)]


def _group_frames(table: pd.DataFrame, keys: list[str]) -> list[tuple[tuple, pd.DataFrame]]:
    """Split a table into (key tuple, rows) groups; one group for the whole table if no keys."""
    if not keys:
        return [((), table)]
    grouped = table.groupby(keys, dropna=False, sort=True)
    return [(key if isinstance(key, tuple) else (key,), frame) for key, frame in grouped]


def _groups(table: pd.DataFrame, column: str, keys: list[str]) -> list[tuple[tuple, np.ndarray]]:
    """Split a column into (key tuple, float values without NaN) groups."""
    groups = []
    for key, frame in _group_frames(table, keys):
        values = frame[column].to_numpy(dtype=float)
        groups.append((key, values[~np.isnan(values)]))
    return groups


def _summarize_values(
    table: pd.DataFrame, column: str, keys: list[str], level: float
) -> pd.DataFrame:
    rows = []
    for key, frame in _group_frames(table, keys):
        values = frame[column].to_numpy(dtype=float)
        present = values[~np.isnan(values)]
        rows.append((*key, *_describe(present, values.size - present.size, level)))
    return _sorted_frame(rows, [*keys, *SUMMARY_COLUMNS], keys)


def _describe(values: np.ndarray, n_missing: int, level: float) -> tuple:
    from scipy import stats as sps

    n = values.size
    mean = float(values.mean()) if n else math.nan
    if n < 2:
        return (n, n_missing, mean, math.nan, math.nan, math.nan, math.nan)
    std = float(values.std(ddof=1))
    sem = std / math.sqrt(n)
    half_width = float(sps.t.ppf(0.5 + level / 2.0, n - 1)) * sem
    return (n, n_missing, mean, std, sem, mean - half_width, mean + half_width)


def _welch(a: np.ndarray, b: np.ndarray, level: float) -> tuple:
    from scipy import stats as sps

    n_a, n_b = a.size, b.size
    mean_a = float(a.mean()) if n_a else math.nan
    mean_b = float(b.mean()) if n_b else math.nan
    std_a = float(a.std(ddof=1)) if n_a > 1 else math.nan
    std_b = float(b.std(ddof=1)) if n_b > 1 else math.nan
    diff = mean_a - mean_b
    if n_a < 2 or n_b < 2:
        return (n_a, mean_a, std_a, n_b, mean_b, std_b, diff, *(math.nan,) * 5)
    var_a, var_b = std_a**2 / n_a, std_b**2 / n_b
    se = math.sqrt(var_a + var_b)
    if se == 0.0:
        p_value = 0.0 if diff != 0.0 else 1.0
        t_stat = math.copysign(math.inf, diff) if diff != 0.0 else math.nan
        return (n_a, mean_a, std_a, n_b, mean_b, std_b, diff, diff, diff, math.nan, t_stat, p_value)
    df = (var_a + var_b) ** 2 / (var_a**2 / (n_a - 1) + var_b**2 / (n_b - 1))
    half_width = float(sps.t.ppf(0.5 + level / 2.0, df)) * se
    t_stat = diff / se
    p_value = float(2.0 * sps.t.sf(abs(t_stat), df))
    row = (n_a, mean_a, std_a, n_b, mean_b, std_b, diff)
    return (*row, diff - half_width, diff + half_width, df, t_stat, p_value)


def _p_value(sample: np.ndarray, reference: np.ndarray, test: str) -> float:
    """Two-sided p-value of ``sample`` against ``reference``; NaN when untestable."""
    from scipy import stats as sps

    if test == "mannwhitney":
        if sample.size == 0 or reference.size == 0:
            return math.nan
        if np.unique(np.concatenate([sample, reference])).size == 1:
            return 1.0
        return float(sps.mannwhitneyu(sample, reference, alternative="two-sided").pvalue)
    return float(_welch(sample, reference, 0.95)[-1])


def _sorted_frame(rows: list[tuple], columns: list[str], keys: list[str]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=columns)
    if keys and not frame.empty:
        frame = frame.sort_values(keys, kind="stable", na_position="last")
    return frame.reset_index(drop=True)
