"""Significance tests between sets of runs: Welch differences and resilience thresholds.

See :mod:`wospp_des.analysis.selection` for the conventions (failed runs, missing
values, groups, intervals).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pandas as pd

from wospp_des.analysis.selection import (
    check_columns,
    check_level,
    check_numeric,
    column_groups,
    group_frames,
    grouping_keys,
    ok_runs,
    sorted_frame,
)
from wospp_des.errors import ConfigError

__all__ = ["compare", "first_significant_difference"]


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
    keys = grouping_keys(by)
    check_level(level)
    check_columns(a, [metric, *keys], "a")
    check_columns(b, [metric, *keys], "b")
    check_numeric(a, metric, "a")
    check_numeric(b, metric, "b")
    groups_a = dict(column_groups(ok_runs(a, include_failed), metric, keys))
    groups_b = dict(column_groups(ok_runs(b, include_failed), metric, keys))
    rows = []
    for key, values_a in groups_a.items():
        if key not in groups_b:
            continue
        values_b = groups_b[key]
        rows.append((*key, *_welch(values_a, values_b, level)))
    columns = [*keys, "n_a", "mean_a", "std_a", "n_b", "mean_b", "std_b"]
    columns += ["diff", "ci_low", "ci_high", "df", "t", "p_value"]
    return sorted_frame(rows, columns, keys)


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
    keys = grouping_keys(by)
    check_columns(runs, [metric, x, *keys], "runs")
    check_numeric(runs, metric, "runs")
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
    for key, group in group_frames(table, keys):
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
    return sorted_frame(rows, columns, keys)


def _welch(a: np.ndarray, b: np.ndarray, level: float) -> tuple:
    """Welch's t-test of ``a`` against ``b`` (:func:`scipy.stats.ttest_ind`).

    The samples' sizes, means and standard deviations, then ``diff`` and its interval
    at ``level``, the Welch–Satterthwaite degrees of freedom, ``t`` and the p-value.
    Zero variance on both sides (which SciPy cannot test) makes the difference exact.
    """
    from scipy import stats as sps

    n_a, n_b = a.size, b.size
    mean_a = float(a.mean()) if n_a else math.nan
    mean_b = float(b.mean()) if n_b else math.nan
    std_a = float(a.std(ddof=1)) if n_a > 1 else math.nan
    std_b = float(b.std(ddof=1)) if n_b > 1 else math.nan
    diff = mean_a - mean_b
    row = (n_a, mean_a, std_a, n_b, mean_b, std_b, diff)
    if n_a < 2 or n_b < 2:
        return (*row, *(math.nan,) * 5)
    if std_a == 0.0 and std_b == 0.0:
        p_value = 0.0 if diff != 0.0 else 1.0
        t_stat = math.copysign(math.inf, diff) if diff != 0.0 else math.nan
        return (*row, diff, diff, math.nan, t_stat, p_value)
    with warnings.catch_warnings():
        # Samples equal up to rounding (a metric that hardly varies) make SciPy warn of
        # precision loss; the test is still the formula's answer, and a report should
        # not print a warning per metric for it.
        warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
        test = sps.ttest_ind(a, b, equal_var=False)
    interval = test.confidence_interval(confidence_level=level)
    return (
        *row,
        float(interval.low),
        float(interval.high),
        float(test.df),
        float(test.statistic),
        float(test.pvalue),
    )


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
