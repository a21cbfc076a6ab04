"""Convergence times: when a metric time series enters a band of values and stays there.

See :mod:`wospp_des.analysis.selection` for the conventions on failed runs.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from wospp_des.analysis.selection import check_columns, select_series
from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import METRICS_COLUMNS

__all__ = ["convergence_time", "convergence_times"]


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
    check_columns(metrics, METRICS_COLUMNS, "metrics")
    _band_bounds(band, tol, rtol, pd.Series([0.0]))  # validate the arguments up front
    series = select_series(metrics, metric, runs, include_failed)
    rows = []
    for run_id, group in series.groupby("run_id", sort=True):
        values = pd.Series(group["value"].to_numpy(), index=group["time"].to_numpy())
        time = convergence_time(values, band, tol=tol, rtol=rtol, stay=stay)
        rows.append((run_id, time))
    return pd.DataFrame(rows, columns=["run_id", "convergence_time"]).astype(
        {"convergence_time": float}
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
