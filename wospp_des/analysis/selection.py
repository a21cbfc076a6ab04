"""Selecting, checking and grouping the rows of result tables, for the statistics.

Conventions shared by the statistics (:mod:`~wospp_des.analysis.summaries`,
:mod:`~wospp_des.analysis.convergence`, :mod:`~wospp_des.analysis.significance`), the
figures and the report:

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

from collections.abc import Sequence

import numpy as np
import pandas as pd

from wospp_des.errors import ConfigError

__all__ = [
    "check_columns",
    "check_level",
    "check_numeric",
    "column_groups",
    "group_frames",
    "grouping_keys",
    "ok_runs",
    "select_series",
    "sorted_frame",
]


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


def grouping_keys(by: Sequence[str] | str | None) -> list[str]:
    """The grouping columns as a list: none, one name, or the names given."""
    if by is None:
        return []
    if isinstance(by, str):
        return [by]
    return list(by)


def check_level(level: float) -> None:
    """Refuse a confidence level outside (0, 1) with a :class:`ConfigError`."""
    if not 0.0 < level < 1.0:
        raise ConfigError(f"confidence level must be in (0, 1), got {level!r}")


def check_columns(table: pd.DataFrame, columns: Sequence[str], name: str) -> None:
    """Refuse a table that lacks any of ``columns``, naming the table (``name``) and the columns."""
    missing = [column for column in columns if column not in table.columns]
    if missing:
        raise ConfigError(f"{name} table has no column(s) {', '.join(map(repr, missing))}")


def check_numeric(table: pd.DataFrame, column: str, name: str) -> None:
    """Refuse a non-numeric ``column`` of the ``name`` table, naming its dtype."""
    if not pd.api.types.is_numeric_dtype(table[column]):
        raise ConfigError(
            f"{name} column {column!r} must be numeric, got dtype {table[column].dtype}"
        )


def select_series(
    metrics: pd.DataFrame, metric: str, runs: pd.DataFrame | None, include_failed: bool
) -> pd.DataFrame:
    """The ``run_id``, ``time``, ``value`` rows of one metric, without the failed runs' rows unless
    ``include_failed``.
    """
    series = metrics.loc[metrics["metric"] == metric, ["run_id", "time", "value"]]
    if runs is None:
        return series
    check_columns(runs, ["run_id"], "runs")
    kept = ok_runs(runs, include_failed)["run_id"]
    return series[series["run_id"].isin(kept)]


def group_frames(table: pd.DataFrame, keys: list[str]) -> list[tuple[tuple, pd.DataFrame]]:
    """Split a table into (key tuple, rows) groups; one group for the whole table if no keys."""
    if not keys:
        return [((), table)]
    grouped = table.groupby(keys, dropna=False, sort=True)
    return [(key if isinstance(key, tuple) else (key,), frame) for key, frame in grouped]


def column_groups(
    table: pd.DataFrame, column: str, keys: list[str]
) -> list[tuple[tuple, np.ndarray]]:
    """Split a column into (key tuple, float values without NaN) groups."""
    groups = []
    for key, frame in group_frames(table, keys):
        values = frame[column].to_numpy(dtype=float)
        groups.append((key, values[~np.isnan(values)]))
    return groups


def sorted_frame(rows: list[tuple], columns: list[str], keys: list[str]) -> pd.DataFrame:
    """A frame of ``rows`` sorted stably by ``keys`` (missing values last), with a fresh index."""
    frame = pd.DataFrame(rows, columns=columns)
    if keys and not frame.empty:
        frame = frame.sort_values(keys, kind="stable", na_position="last")
    return frame.reset_index(drop=True)
