"""Tidy forms of the result tables: a topology label, consistent dtypes, runs joined to metrics.

:func:`~wospp_des.analysis.load.load_results` applies :func:`tidy_runs` to the ``runs``
table it reads; :meth:`~wospp_des.analysis.load.Results.tidy` joins the metric series to
their runs with :func:`join_metrics`.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from wospp_des.analysis.labels import is_identifier_column

__all__ = ["TOPOLOGY_LABEL", "join_metrics", "tidy_runs", "topology_labels"]

#: Name of the label column :func:`tidy_runs` adds to ``runs``.
TOPOLOGY_LABEL = "topology"


def _word(value: object) -> str:
    if isinstance(value, float) and value.is_integer():
        return f"{value:g}"
    return str(value)


def topology_labels(runs: pd.DataFrame) -> pd.Series:
    """One label per run naming its topology: the kind and the parameters it was given.

    ``random_disc n=50 radius=3.34`` for a generated swarm, ``intel_lab`` for a shipped
    deployment, ``graphml path=lab.graphml`` for a file: every run has one, whatever
    its kind, so a ``groupby`` on it keeps all runs (a ``groupby`` on ``topology.n``
    drops those of deployments, where it is missing).

    Parameters
    ----------
    runs
        A ``runs`` table with ``topology.*`` columns.

    Returns
    -------
    pandas.Series
        Strings, indexed like ``runs``; ``unknown`` for a run without topology columns.
    """
    keys = [str(c) for c in runs.columns if str(c).startswith("topology.")]
    label = pd.Series("", index=runs.index, dtype="str")
    if "topology.kind" in runs.columns:
        kind = runs["topology.kind"]
        label = kind.map(lambda v: v if isinstance(v, str) else "").astype("str")
    for key in keys:
        if key == "topology.kind":
            continue
        column = runs[key]
        word = f" {key.removeprefix('topology.')}=" + column.map(_word).astype("str")
        label = label + word.where(column.notna(), "")
    labels = label.str.strip().replace("", "unknown")
    return pd.Series(labels, index=runs.index, name=TOPOLOGY_LABEL, dtype="str")


def _integral(column: pd.Series) -> bool:
    values = column.dropna()
    if not pd.api.types.is_numeric_dtype(values) or pd.api.types.is_bool_dtype(values):
        return False
    return bool(((values % 1) == 0).all())


def tidy_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with consistent dtypes and a ``topology`` label column.

    * A column holding no value at all (``params.threshold`` when every run uses the
      default) becomes float64 NaN instead of an object column of ``None``.
    * Node-id columns (``leader``, an interleaved layer's ``<label>_leader``) whose
      values are whole numbers become nullable integers (``Int64``): ``8``, not
      ``8.0``, and missing where no leader was found.
    * ``topology`` (:func:`topology_labels`) is added before the first ``topology.*``
      column, unless the table already has a column of that name.

    Values are unchanged; only their types are.
    """
    out = runs.copy()
    for name in out.columns:
        column = out[name]
        if column.dtype == object and column.isna().all():
            out[name] = column.astype("float64")
        elif is_identifier_column(str(name)) and _integral(column):
            out[name] = column.astype("Int64")
    if TOPOLOGY_LABEL not in out.columns:
        position = next(
            (i for i, c in enumerate(out.columns) if str(c).startswith("topology.")),
            len(out.columns),
        )
        out.insert(position, TOPOLOGY_LABEL, topology_labels(out))
    return out


def join_metrics(
    runs: pd.DataFrame,
    metrics: pd.DataFrame,
    *,
    sweep_keys: Sequence[str] = (),
    metric: str | Sequence[str] | None = None,
    columns: Sequence[str] = (),
) -> pd.DataFrame:
    """The metric series joined to their runs: one row per run, time and metric.

    Parameters
    ----------
    runs, metrics
        The ``runs`` and ``metrics`` tables.
    sweep_keys
        Swept columns to carry (after ``primitive`` and ``topology``).
    metric
        Keep only this metric (or these).
    columns
        Further ``runs`` columns to carry (summary metrics, parameters).

    Returns
    -------
    pandas.DataFrame
        ``run_id``, ``primitive``, ``topology``, the sweep keys, ``replicate``,
        ``seed``, the extra ``columns``, then ``time``, ``metric``, ``value``; only runs
        that have metrics (failed runs have none).
    """
    wanted = ["run_id", "primitive", TOPOLOGY_LABEL, *sweep_keys, "replicate", "seed", *columns]
    keep = [c for c in dict.fromkeys(wanted) if c in runs.columns]
    series = metrics
    if metric is not None:
        names = [metric] if isinstance(metric, str) else list(metric)
        series = metrics[metrics["metric"].isin(names)]
    joined = runs[keep].merge(series, on="run_id", how="inner", validate="one_to_many")
    return joined.reset_index(drop=True)
