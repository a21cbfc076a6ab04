"""Outcomes of runs and intervals that respect a metric's bounds.

A run either reaches a primitive's goal or it does not: the boolean columns
``leader_found`` (leader election) and ``synced`` (synchronisation) say which, and the
``time_to_*`` columns give when, NaN where the condition does not hold at the horizon.
In a sweep that mixes primitives, the same columns are also missing for the runs of
primitives they do not apply to. This module tells the two apart and computes the
intervals the report and the command line show.

Applicability of a column to a run (:func:`applicable_mask`):

* a boolean outcome column applies to the runs that have a value in it (primitives
  that do not report it leave it missing);
* a ``time_to_*`` column with a boolean companion (:data:`OUTCOME_COMPANIONS`:
  ``time_to_one_leader`` ↔ ``leader_found``, ``time_to_sync`` ↔ ``synced``) applies to
  the runs whose companion has a value; the condition was reached where the time has a
  value;
* any other column applies to the runs of every primitive (column ``primitive``) of
  which at least one run in the table has a value in it; without a ``primitive``
  column, to every run.

Intervals (:func:`interval_method`):

* rates of boolean outcomes get the Wilson score interval (:func:`wilson_interval`),
  which stays in [0, 1] and is not degenerate at 0 or n successes;
* metrics that cannot be negative get a percentile bootstrap of the mean
  (:func:`bootstrap_mean_interval`), which stays within the range of the values and so
  never goes below 0: times (``time_*``), counts (``candidates_final``, ``reentries``,
  ``waves_reentrant``, ...), estimates (``n_est_*``), ``r_rms``, ``dphi_max*``, wall
  time; in general every metric whose name does not mark it as signed and whose values
  in the table are all at least 0;
* signed metrics (names containing ``deviation``, such as ``n_est_deviation_pct``, or
  with a negative value in the table) keep the Student t interval.

The bootstrap draws from a numpy Generator seeded with :data:`BOOTSTRAP_SEED`, a new one
per interval, so a report is the same every time it is written and one interval does not
depend on which others were computed before it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
import pandas as pd

from wospp_des.analysis.selection import group_frames
from wospp_des.experiment.columns import BOOKKEEPING_COLUMNS, IDENTIFIER_COLUMNS

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "OUTCOME_COMPANIONS",
    "applicable_mask",
    "bootstrap_mean_interval",
    "interval_method",
    "is_outcome_column",
    "outcome_columns",
    "success_counts",
    "success_rates",
    "wilson_interval",
]

#: ``time_to_*`` columns and the boolean outcome that says whether the time was reached.
OUTCOME_COMPANIONS: dict[str, str] = {
    "time_to_one_leader": "leader_found",
    "time_to_sync": "synced",
}

#: Seed of the bootstrap's Generator (fixed, so reports are deterministic).
BOOTSTRAP_SEED = 20240601
#: Resamples per bootstrap interval.
BOOTSTRAP_RESAMPLES = 2000


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``successes / n``.

    Unlike the normal approximation it stays in [0, 1] and has a width at 0 and at n
    successes: 10 of 10 gives about [0.72, 1] at 95 %.

    Parameters
    ----------
    successes
        Number of runs where the outcome holds, in ``[0, n]``.
    n
        Number of runs.
    level
        Confidence level, in (0, 1).

    Returns
    -------
    tuple of float
        ``(low, high)``; exactly 0 (1) at the low (high) end when no (every) run
        succeeded; ``(nan, nan)`` for ``n = 0``.

    Raises
    ------
    ValueError
        If ``successes`` is not in ``[0, n]`` or ``level`` not in (0, 1).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"confidence level must be in (0, 1), got {level!r}")
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n], got {successes} of {n}")
    if n == 0:
        return math.nan, math.nan
    from scipy import stats as sps

    z = float(sps.norm.ppf(0.5 + level / 2.0))
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def bootstrap_mean_interval(
    values: np.ndarray,
    level: float = 0.95,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values``.

    Every resampled mean lies between the smallest and the largest value, so the
    interval does too: a metric that cannot be negative gets no negative bound.

    Parameters
    ----------
    values
        The values (no NaN).
    level
        Confidence level, in (0, 1).
    resamples
        Number of bootstrap resamples.
    seed
        Seed of the numpy Generator drawing the resamples.

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(nan, nan)`` with fewer than two values.
    """
    data = np.asarray(values, dtype=float)
    if data.size < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, data.size, size=(resamples, data.size))].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return float(low), float(high)


def interval_method(metric: str, values: Iterable[float] = ()) -> str:
    """Which interval a metric's mean gets: ``"bootstrap"`` or ``"t"``.

    Parameters
    ----------
    metric
        The column or series name.
    values
        Its values in the table (NaN allowed); a negative one makes it signed.

    Returns
    -------
    str
        ``"t"`` for signed metrics (the name contains ``deviation``, or a value is
        negative), ``"bootstrap"`` for metrics bounded below by 0.
    """
    if "deviation" in metric:
        return "t"
    data = np.asarray(list(values), dtype=float)
    if data.size and np.nanmin(data, initial=0.0) < 0.0:
        return "t"
    return "bootstrap"


def is_outcome_column(series: pd.Series) -> bool:
    """True for a column of outcomes (``leader_found``), also when stored as objects.

    A mixed sweep stores a boolean column with missing values (runs of other
    primitives) as objects; it still counts when every present value is a bool.
    """
    if pd.api.types.is_bool_dtype(series):
        return True
    if series.dtype != object:
        return False
    values = series.dropna()
    return len(values) > 0 and all(isinstance(v, bool | np.bool_) for v in values)


def outcome_columns(runs: pd.DataFrame, exclude: Iterable[str] = ()) -> list[str]:
    """The boolean outcome columns of a ``runs`` table with at least one value, in order.

    Bookkeeping, parameter (dotted or ``primitive``) and identifier columns are never
    outcomes.
    """
    excluded = set(exclude) | set(BOOKKEEPING_COLUMNS) | set(IDENTIFIER_COLUMNS)
    return [
        str(name)
        for name in runs.columns
        if name not in excluded
        and "." not in str(name)
        and name != "primitive"
        and runs[name].notna().any()
        and is_outcome_column(runs[name])
    ]


def success_counts(series: pd.Series) -> tuple[int, int]:
    """Runs where a boolean outcome holds, and runs it applies to (missing values skipped).

    Returns
    -------
    tuple of int
        ``(successes, n)``; the rate is ``successes / n``.
    """
    present = series.dropna()
    return int((present == True).sum()), len(present)  # noqa: E712 (object columns hold bools)


def applicable_mask(runs: pd.DataFrame, column: str) -> pd.Series:
    """Which runs a result column applies to (see the module docstring for the rule).

    Parameters
    ----------
    runs
        The ``runs`` table.
    column
        A result column of it.

    Returns
    -------
    pandas.Series of bool
        Aligned with ``runs``: True where the column applies. Where it applies and has
        no value, the condition was not reached (for ``time_to_*``) or the value is
        missing for another reason.
    """
    if column not in runs.columns:
        return pd.Series(False, index=runs.index)
    companion = OUTCOME_COMPANIONS.get(column)
    if companion is not None and companion in runs.columns:
        return runs[companion].notna()
    if is_outcome_column(runs[column]):
        return runs[column].notna()
    if "primitive" not in runs.columns:
        return pd.Series(True, index=runs.index)
    primitives = runs.loc[runs[column].notna(), "primitive"].unique()
    return runs["primitive"].isin(primitives)


def success_rates(
    runs: pd.DataFrame, column: str, keys: Sequence[str] = (), *, level: float = 0.95
) -> pd.DataFrame:
    """Per point of ``keys``: successes, runs, rate and Wilson interval of an outcome.

    Parameters
    ----------
    runs
        The ``runs`` table (already reduced to the analysed runs).
    column
        A boolean outcome column; runs without a value in it are not counted.
    keys
        Columns identifying a point.
    level
        Confidence level of the interval, in (0, 1).

    Returns
    -------
    pandas.DataFrame
        One row per point, sorted by ``keys``: the keys, ``successes``, ``n``, ``rate``
        (NaN for ``n = 0``), ``ci_low`` and ``ci_high``.
    """
    rows = []
    for key, frame in group_frames(runs, list(keys)):
        successes, n = success_counts(frame[column])
        low, high = wilson_interval(successes, n, level)
        rows.append((*key, successes, n, successes / n if n else np.nan, low, high))
    frame = pd.DataFrame(rows, columns=[*keys, "successes", "n", "rate", "ci_low", "ci_high"])
    if keys:
        frame = frame.sort_values(list(keys), kind="stable").reset_index(drop=True)
    return frame
