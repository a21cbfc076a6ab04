"""Read a results directory written by ``wospp run CONFIG --out DIR``.

A results directory holds (design brief, section 5, "The result contract"):

``runs.parquet``
    One row per run: ``run_id, replicate, seed, status, error, wall_s, version,
    config_hash``, one column per swept key named by its dotted path, the fixed
    parameters and the summary metrics.
``metrics.parquet``
    Long format: ``run_id, time, metric, value``.
``traces.parquet`` (optional)
    ``run_id, time, agent, event, sender, wave_initiator, wave_start``.
``manifest.json``, ``experiment.toml`` (optional)
    The manifest (``name``, ``config_hash``, ``version``, ``sweep_keys``) and a copy of
    the config.

Each table may be a single Parquet file or a Parquet dataset folder of that name.
:func:`load_results` reads them into a :class:`Results` with tidy ``runs``
(:func:`~wospp_des.analysis.tables.tidy_runs`: a ``topology`` label column, float NaN
instead of object columns of ``None``, nullable integer node ids); the page
``docs/results.md`` shows how to use them.
"""

from __future__ import annotations

import tomllib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from wospp_des.analysis.labels import is_parameter_column
from wospp_des.analysis.tables import join_metrics, tidy_runs
from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import METRICS_COLUMNS
from wospp_des.experiment.store import read_manifest

__all__ = ["Results", "ResultsWarning", "fixed_parameters", "infer_sweep_keys", "load_results"]


class ResultsWarning(UserWarning):
    """A results directory was read in part: an unreadable part file was skipped."""


#: Columns a ``runs`` table must have to be read (the rest of the contract is optional here).
RUNS_COLUMNS: tuple[str, ...] = ("run_id", "status")


@dataclass(frozen=True)
class Results:
    """The tables of one results directory.

    Attributes
    ----------
    path
        The results directory.
    runs
        One row per run (all runs, failed ones included), with the derived
        ``topology`` label column (:func:`~wospp_des.analysis.tables.topology_labels`).
    metrics
        Metric time series in long format: ``run_id, time, metric, value``.
    traces
        The event traces, or None when the directory has none.
    sweep_keys
        The swept dotted keys, from the manifest when it lists them, otherwise the dotted
        columns of ``runs`` whose values vary across runs.
    manifest
        The parsed ``manifest.json``; empty when the file is absent.
    config
        The parsed ``experiment.toml``; empty when the file is absent.
    """

    path: Path
    runs: pd.DataFrame
    metrics: pd.DataFrame
    traces: pd.DataFrame | None
    sweep_keys: tuple[str, ...]
    manifest: Mapping[str, Any]
    config: Mapping[str, Any]

    @property
    def fixed_parameters(self) -> dict[str, Any]:
        """Parameters that are the same in every run and not swept.

        Returns
        -------
        dict
            Column name to value, see :func:`fixed_parameters`.
        """
        return fixed_parameters(self.runs, self.sweep_keys)

    def tidy(
        self, metric: str | Sequence[str] | None = None, *, columns: Sequence[str] = ()
    ) -> pd.DataFrame:
        """The metric series joined to their runs (long format, one row per value).

        Parameters
        ----------
        metric
            Keep only this metric (or these).
        columns
            Further ``runs`` columns to carry, e.g. a summary metric.

        Returns
        -------
        pandas.DataFrame
            ``run_id, primitive, topology``, the sweep keys, ``replicate, seed``,
            ``columns``, then ``time, metric, value``
            (:func:`~wospp_des.analysis.tables.join_metrics`).
        """
        return join_metrics(
            self.runs, self.metrics, sweep_keys=self.sweep_keys, metric=metric, columns=columns
        )

    @property
    def name(self) -> str:
        """The experiment name from the manifest or config, else the folder name.

        Returns
        -------
        str
            The experiment name.
        """
        name = self.manifest.get("name")
        if not name:
            experiment = self.config.get("experiment", {})
            name = experiment.get("name") if isinstance(experiment, Mapping) else None
        return str(name) if name else self.path.name


def load_results(
    path: str | Path,
    *,
    tables: Sequence[str] = ("runs", "metrics", "traces"),
    runs_table: Any = None,
) -> Results:
    """Load a results directory into a :class:`Results`.

    A dataset folder that cannot be read whole (a truncated or garbled part) is read
    part by part: the bad parts are skipped and named in a :class:`ResultsWarning`.

    Parameters
    ----------
    path
        The directory given to ``wospp run ... --out``.
    tables
        The tables to read (``runs`` always is); the others are left empty (``traces``
        None), e.g. ``("runs",)`` for a quick overview of a sweep with large traces.
    runs_table
        The ``runs`` table as :func:`pyarrow.parquet.read_table` reads it, when the
        caller has it already (a sweep that just wrote it,
        :meth:`~wospp_des.experiment.store.ResultStore.runs_table`): not read again.

    Returns
    -------
    Results
        All runs (failed ones included; the statistics functions drop them by default),
        the metric series, the traces if present, the swept keys and the manifest.

    Raises
    ------
    ConfigError
        If ``path`` is not a directory, lacks ``runs.parquet`` or ``metrics.parquet``,
        a table cannot be read, a table lacks a contract column, or ``manifest.json`` or
        ``experiment.toml`` is malformed. The message names the folder and the file.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise ConfigError("not a results directory (no such folder)", source=str(folder))
    if runs_table is not None:
        read: pd.DataFrame | None = _decategorize(runs_table.to_pandas())
    else:
        read = _read_table(folder, "runs", required=True, columns=RUNS_COLUMNS)
    assert read is not None
    runs = read
    runs = tidy_runs(runs)
    if "metrics" in tables:
        metrics = _read_table(folder, "metrics", required=True, columns=METRICS_COLUMNS)
    else:
        metrics = pd.DataFrame({name: [] for name in METRICS_COLUMNS})
    traces = None
    if "traces" in tables:
        traces = _read_table(
            folder, "traces", required=False, columns=("run_id",), nullable_ints=True
        )
    assert runs is not None and metrics is not None
    manifest = read_manifest(folder) or {}
    config = _read_config(folder)
    sweep_keys = _sweep_keys_from_manifest(manifest, runs)
    if sweep_keys is None:
        sweep_keys = infer_sweep_keys(runs)
    return Results(
        path=folder,
        runs=runs,
        metrics=metrics,
        traces=traces,
        sweep_keys=sweep_keys,
        manifest=manifest,
        config=config,
    )


def infer_sweep_keys(runs: pd.DataFrame) -> tuple[str, ...]:
    """Infer the swept keys of a ``runs`` table: dotted columns whose values vary.

    Parameters
    ----------
    runs
        The ``runs`` table (all runs; failed runs count, their parameters were set).

    Returns
    -------
    tuple of str
        Dotted column names with more than one distinct value (missing values count as a
        value), in column order.
    """
    keys = []
    for name in runs.columns:
        if "." in str(name) and runs[name].nunique(dropna=False) > 1:
            keys.append(str(name))
    return tuple(keys)


def fixed_parameters(runs: pd.DataFrame, sweep_keys: Sequence[str] = ()) -> dict[str, Any]:
    """Return the parameters that have one value across all runs and are not swept.

    Parameters
    ----------
    runs
        The ``runs`` table.
    sweep_keys
        Swept keys to leave out (a one-point sweep still counts as swept).

    Returns
    -------
    dict
        Parameter column (dotted path or ``primitive``) to its single value, in column
        order. Columns that are missing in every run are left out.
    """
    fixed: dict[str, Any] = {}
    for name in runs.columns:
        if not is_parameter_column(str(name)) or name in sweep_keys:
            continue
        values = runs[name].dropna().unique()
        if len(values) == 1 and runs[name].notna().all():
            value = values[0]
            fixed[str(name)] = value.item() if hasattr(value, "item") else value
    return fixed


def _read_table(
    folder: Path, stem: str, *, required: bool, columns: Sequence[str], nullable_ints: bool = False
) -> pd.DataFrame | None:
    """Read ``folder/<stem>.parquet`` (file or dataset folder) and check its columns.

    ``nullable_ints`` reads integer columns as pandas' nullable ``Int64`` (a trace's node
    columns, as the engine gives them) rather than as float64 when values are missing.
    """
    path = folder / f"{stem}.parquet"
    if not path.exists():
        if required:
            raise ConfigError(f"not a results directory: missing {path.name}", source=str(folder))
        return None
    kwargs: dict[str, Any] = {}
    if nullable_ints:
        import pyarrow as pa

        kwargs["types_mapper"] = {pa.int64(): pd.Int64Dtype()}.get
    try:
        if nullable_ints:
            import pyarrow.parquet as pq

            table = pq.read_table(path).to_pandas(**kwargs)
        else:
            table = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several unrelated types
        if not path.is_dir():
            raise ConfigError(f"cannot read Parquet table: {exc}", source=str(path)) from exc
        table = _read_parts(path, kwargs)
    missing = [name for name in columns if name not in table.columns]
    if missing:
        raise ConfigError(
            f"missing column(s) {', '.join(missing)} required by the result contract",
            source=str(path),
        )
    return _decategorize(table)


def _read_parts(folder: Path, to_pandas_kwargs: dict[str, Any] | None = None) -> pd.DataFrame:
    """Read a dataset folder part by part, skipping (with a warning) the unreadable ones.

    Used when the folder cannot be read as one dataset, which one truncated or garbled
    part is enough for; the readable parts are cast to the union of their schemas (the
    schema part's first, when it is readable).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables, bad = [], []
    for part in sorted(folder.glob("*.parquet")):
        try:
            tables.append(pq.read_table(part))
        except Exception as exc:  # pyarrow raises several unrelated types
            bad.append(f"{part.name} ({type(exc).__name__}: {' '.join(str(exc).split())})")
    for name in bad:
        warnings.warn(
            f"{folder}: skipped unreadable part {name}; `wospp check "
            f"{folder.parent} --repair` moves it aside",
            ResultsWarning,
            stacklevel=4,
        )
    if not tables:
        raise ConfigError("no readable part", source=str(folder))
    try:
        table = pa.concat_tables(tables, promote_options="permissive")
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise ConfigError(f"parts do not fit together: {exc}", source=str(folder)) from exc
    return table.to_pandas(**(to_pandas_kwargs or {}))


def _decategorize(table: pd.DataFrame) -> pd.DataFrame:
    """Turn categorical columns (Parquet dataset partitions) back into plain values."""
    converted = {}
    for name in table.columns:
        column = table[name]
        if isinstance(column.dtype, pd.CategoricalDtype):
            converted[name] = column.astype(column.cat.categories.dtype)
    if not converted:
        return table
    return table.assign(**converted)


def _read_config(folder: Path) -> dict[str, Any]:
    path = folder / "experiment.toml"
    if not path.is_file():
        return {}
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read config copy: {exc}", source=str(path)) from exc


def _sweep_keys_from_manifest(
    manifest: Mapping[str, Any], runs: pd.DataFrame
) -> tuple[str, ...] | None:
    """The manifest's ``sweep_keys`` that are columns of ``runs``; None if not listed."""
    keys = manifest.get("sweep_keys")
    if not isinstance(keys, list) or not all(isinstance(key, str) for key in keys):
        return None
    return tuple(key for key in keys if key in runs.columns)
