"""The results directory: Parquet dataset folders that survive a kill at any moment.

Layout of ``DIR`` (the result contract, design brief section 5)::

    DIR/experiment.toml     copy of the config
    DIR/manifest.json       name, config_hash, version, sweep_keys, n_runs, ...
    DIR/runs.parquet/       one row per run
    DIR/metrics.parquet/    run_id, time, metric, value
    DIR/traces.parquet/     run_id, time, agent, event, sender, wave_initiator, wave_start

Each ``*.parquet`` is a dataset folder readable with ``pandas.read_parquet``. A finished
run adds one part file per table, ``part-<run_id>.parquet``, written under a hidden
temporary name and renamed into place (:func:`os.replace`), so readers and a resumed
sweep only ever see complete parts. The runs part is written last: a run is finished
when its ``runs`` part exists. Rewriting a run (a resumed sweep redoing an unfinished
run) replaces its parts, never duplicates them.

Readers such as :mod:`pyarrow.dataset` take a folder's schema from its first file, so
each folder starts with a zero-row part ``part-0-schema.parquet`` (it sorts before every
run part) holding the union of the columns of all parts, each with the widest type seen
(null < bool < int64 < float64 < string). It is rewritten, before the run part that
needs it, whenever a new column or a wider type appears. Failed runs therefore need no
placeholder columns, and a column's type never depends on which run finished first.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import BOOKKEEPING_COLUMNS, METRICS_COLUMNS, TRACES_COLUMNS

__all__ = [
    "BOOKKEEPING_TYPES",
    "METRICS_TYPES",
    "SCHEMA_PART",
    "TABLES",
    "TRACES_TYPES",
    "PartTable",
    "ResultStore",
    "column_types",
    "value_type",
    "widen",
]

#: The tables of a results directory (each ``DIR/<name>.parquet``).
TABLES = ("runs", "metrics", "traces")
#: File name of the zero-row part that carries a folder's schema.
SCHEMA_PART = "part-0-schema.parquet"
#: Types of the bookkeeping columns of ``runs``, in column order.
BOOKKEEPING_TYPES: Mapping[str, pa.DataType] = dict(
    zip(
        BOOKKEEPING_COLUMNS,
        [
            pa.string(),  # run_id
            pa.int64(),  # replicate
            pa.int64(),  # seed
            pa.string(),  # status
            pa.string(),  # error
            pa.float64(),  # wall_s
            pa.string(),  # version
            pa.string(),  # config_hash
        ],
        strict=True,
    )
)
#: Types of ``metrics``.
METRICS_TYPES: Mapping[str, pa.DataType] = dict(
    zip(METRICS_COLUMNS, (pa.string(), pa.float64(), pa.string(), pa.float64()), strict=True)
)
#: Types of ``traces``; the node columns take the type of the graph's node ids.
TRACES_TYPES: Mapping[str, pa.DataType] = dict(
    zip(
        TRACES_COLUMNS,
        (pa.string(), pa.float64(), pa.null(), pa.string(), pa.null(), pa.null(), pa.float64()),
        strict=True,
    )
)

_ORDER = (pa.null(), pa.bool_(), pa.int64(), pa.float64(), pa.string())
_MANIFEST = "manifest.json"
_CONFIG_COPY = "experiment.toml"
_TMP_PREFIX = ".tmp-"


# -- types -------------------------------------------------------------------------------
def value_type(value: Any) -> pa.DataType:
    """Column type of one Python value: null, bool, int64, float64 or string.

    Tables, lists and other objects are stored as JSON text (type string).
    """
    if value is None:
        return pa.null()
    if isinstance(value, bool | np.bool_):
        return pa.bool_()
    if isinstance(value, int | np.integer):
        return pa.int64()
    if isinstance(value, float | np.floating):
        return pa.float64()
    return pa.string()


def _kind(dtype: pa.DataType) -> pa.DataType:
    """The lattice type an Arrow type is stored as."""
    if pa.types.is_null(dtype):
        return pa.null()
    if pa.types.is_boolean(dtype):
        return pa.bool_()
    if pa.types.is_integer(dtype):
        return pa.int64()
    if pa.types.is_floating(dtype):
        return pa.float64()
    return pa.string()


def widen(a: pa.DataType, b: pa.DataType) -> pa.DataType:
    """The narrowest type holding both (null < bool < int64 < float64 < string)."""
    return max(_kind(a), _kind(b), key=_ORDER.index)


def column_types(rows: Iterable[Mapping[str, Any]]) -> dict[str, pa.DataType]:
    """Union of the columns of ``rows`` with the widest type of each, in first-seen order."""
    types: dict[str, pa.DataType] = {}
    for row in rows:
        for key, value in row.items():
            types[key] = widen(types.get(key, pa.null()), value_type(value))
    return types


def _cell(value: Any, dtype: pa.DataType) -> Any:
    if value is None:
        return None
    if pa.types.is_string(dtype):
        return value if isinstance(value, str) else json.dumps(value, default=str)
    if isinstance(value, np.generic):
        return value.item()
    return value


def row_table(row: Mapping[str, Any]) -> pa.Table:
    """A one-row Arrow table from a dict of Python values (types by :func:`value_type`)."""
    arrays, names = [], []
    for key, value in row.items():
        dtype = value_type(value)
        arrays.append(pa.array([_cell(value, dtype)], type=dtype))
        names.append(key)
    return pa.Table.from_arrays(arrays, names=names)


def _column(series: pd.Series) -> pa.Array:
    """One DataFrame column as an Arrow array of its lattice type.

    Categoricals become strings; columns Arrow cannot type as one scalar type (tuples as
    node ids, mixed ints and strings) become JSON text.
    """
    try:
        array = pa.array(series, from_pandas=True)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        array = None
    if array is not None and pa.types.is_dictionary(array.type):
        return array.cast(pa.string())
    if array is not None and (pa.types.is_string(array.type) or _kind(array.type) != pa.string()):
        return array.cast(_kind(array.type))
    values = [None if v is None or v is pd.NA or v != v else v for v in series.tolist()]
    return pa.array([_cell(v, pa.string()) for v in values], type=pa.string())


def frame_table(frame: pd.DataFrame) -> pa.Table:
    """An Arrow table from a DataFrame, each column cast to its lattice type, no metadata."""
    return pa.Table.from_arrays(
        [_column(frame[name]) for name in frame.columns], names=[str(c) for c in frame.columns]
    )


# -- files -------------------------------------------------------------------------------
def _write_atomic(path: Path, write: Any) -> None:
    """Call ``write(tmp_path)`` then rename ``tmp_path`` to ``path``."""
    tmp = path.with_name(f"{_TMP_PREFIX}{os.getpid()}-{path.name}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_text(path: Path, text: str) -> None:
    _write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


class PartTable:
    """One Parquet dataset folder: run parts plus the schema part.

    Parameters
    ----------
    folder
        The dataset folder (created if missing).
    types
        Columns known in advance and their types (kept first, in this order).
    """

    def __init__(self, folder: Path, types: Mapping[str, pa.DataType]) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        for stale in self.folder.glob(f"{_TMP_PREFIX}*"):
            stale.unlink()
        self.types: dict[str, pa.DataType] = dict(types)
        schema_path = self.folder / SCHEMA_PART
        if schema_path.exists():
            for f in pq.read_schema(schema_path):
                self.types[f.name] = widen(self.types.get(f.name, pa.null()), f.type)
        self._write_schema()

    @property
    def schema(self) -> pa.Schema:
        """The folder's schema: every column seen, with its widest type."""
        return pa.schema([pa.field(k, v) for k, v in self.types.items()])

    def _write_schema(self) -> None:
        empty = self.schema.empty_table()
        _write_atomic(self.folder / SCHEMA_PART, lambda tmp: pq.write_table(empty, tmp))

    def part_path(self, name: str) -> Path:
        """Path of the part file of ``name`` (a run id)."""
        return self.folder / f"part-{name}.parquet"

    def write(self, name: str, table: pa.Table) -> None:
        """Write ``table`` as the part of ``name``, widening the schema part first if needed."""
        changed = False
        for f in table.schema:
            wider = widen(self.types.get(f.name, pa.null()), f.type)
            if f.name not in self.types or wider != self.types[f.name]:
                self.types[f.name] = wider
                changed = True
        if changed:
            self._write_schema()
        target = pa.schema([pa.field(f.name, self.types[f.name]) for f in table.schema])
        table = table.cast(target).replace_schema_metadata(None)
        _write_atomic(self.part_path(name), lambda tmp: pq.write_table(table, tmp))

    def names(self) -> set[str]:
        """Names (run ids) of the parts present."""
        return {
            p.name[len("part-") : -len(".parquet")]
            for p in self.folder.glob("part-*.parquet")
            if p.name != SCHEMA_PART
        }


class ResultStore:
    """A results directory being written by a sweep.

    Use :meth:`open`; then :meth:`completed` for the runs to skip and :meth:`write`
    for each finished run.

    Parameters
    ----------
    root
        The directory.
    run_types
        Known columns of ``runs`` after the bookkeeping ones (the parameters) and their
        types.
    traces
        Whether runs carry traces (creates ``traces.parquet``).
    """

    def __init__(self, root: Path, run_types: Mapping[str, pa.DataType], *, traces: bool) -> None:
        self.root = Path(root)
        self.runs = PartTable(self.root / "runs.parquet", {**BOOKKEEPING_TYPES, **run_types})
        self.metrics = PartTable(self.root / "metrics.parquet", METRICS_TYPES)
        self.traces = PartTable(self.root / "traces.parquet", TRACES_TYPES) if traces else None

    @classmethod
    def open(
        cls,
        root: str | Path,
        *,
        manifest: Mapping[str, Any],
        config_text: str,
        run_types: Mapping[str, pa.DataType],
        traces: bool,
        force: bool = False,
    ) -> ResultStore:
        """Open ``root`` for a sweep, refusing results of another config.

        Parameters
        ----------
        root
            The results directory (created if missing).
        manifest
            The sweep's manifest; its ``config_hash`` must match the one in ``root``.
        config_text
            The config, copied to ``root/experiment.toml``.
        run_types
            Parameter columns of ``runs`` and their types.
        traces
            Whether to create ``traces.parquet``.
        force
            Replace results of another config: removes ``runs.parquet``,
            ``metrics.parquet``, ``traces.parquet``, ``manifest.json`` and
            ``experiment.toml`` from ``root`` -- nothing else, nothing outside it.

        Raises
        ------
        ConfigError
            ``root`` is a file, or holds results of another config (or results without
            a manifest) and ``force`` is false.
        """
        root = Path(root)
        if root.exists() and not root.is_dir():
            raise ConfigError("results directory is a file", source=str(root))
        existing = read_manifest(root)
        has_tables = any((root / f"{t}.parquet").exists() for t in TABLES)
        conflict = None
        if existing is not None and existing.get("config_hash") != manifest["config_hash"]:
            conflict = (
                f"holds results of another config (experiment {existing.get('name')!r}, "
                f"config_hash {existing.get('config_hash')}; this config has "
                f"{manifest['config_hash']})"
            )
        elif existing is None and has_tables:
            conflict = "holds result tables but no manifest.json"
        if conflict is not None:
            if not force:
                raise ConfigError(
                    f"{conflict}: use another --out, or --force to replace them",
                    source=str(root),
                )
            clear(root)
        root.mkdir(parents=True, exist_ok=True)
        _write_text(root / _CONFIG_COPY, config_text)
        _write_text(root / _MANIFEST, json.dumps(dict(manifest), indent=2) + "\n")
        return cls(root, run_types, traces=traces)

    def completed(self, *, retry_failed: bool = False) -> set[str]:
        """Run ids already in ``runs`` (only the ``ok`` ones if ``retry_failed``)."""
        done = self.runs.names()
        if not retry_failed or not done:
            return done
        table = pq.read_table(self.runs.folder, columns=["run_id", "status"])
        failed = {
            rid
            for rid, status in zip(
                table["run_id"].to_pylist(), table["status"].to_pylist(), strict=True
            )
            if status != "ok"
        }
        return done - failed

    def write(
        self,
        run_id: str,
        row: Mapping[str, Any],
        metrics: pd.DataFrame | None,
        trace: pd.DataFrame | None,
    ) -> None:
        """Store one finished run: trace and metrics parts first, the runs part last."""
        if trace is not None and self.traces is not None:
            self.traces.write(run_id, frame_table(trace))
        if metrics is not None:
            self.metrics.write(run_id, frame_table(metrics))
        self.runs.write(run_id, row_table(row))

    def read_run(self, run_id: str) -> dict[str, Any]:
        """The ``runs`` row of one run as a dict."""
        frame = pd.read_parquet(self.runs.part_path(run_id))
        return frame.iloc[0].to_dict()


def read_manifest(root: str | Path) -> dict[str, Any] | None:
    """``root/manifest.json`` as a dict, or None if absent.

    Raises
    ------
    ConfigError
        The manifest exists but is not a JSON object.
    """
    path = Path(root) / _MANIFEST
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read manifest: {exc}", source=str(path)) from None
    if not isinstance(manifest, dict):
        raise ConfigError("manifest must be a JSON object", source=str(path))
    return manifest


def clear(root: str | Path) -> None:
    """Remove the results of ``root``: its tables, manifest and config copy, nothing else."""
    root = Path(root)
    for name in [f"{t}.parquet" for t in TABLES] + [_MANIFEST, _CONFIG_COPY]:
        path = root / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()
