"""Parquet part files: typed tables, atomic and exclusive writes, one folder per table.

Each table of a results directory (:mod:`wospp_des.experiment.store`) is a dataset
folder readable with ``pandas.read_parquet``. A finished run adds one part file per
table, ``part-<run_id>.parquet``, written under a hidden temporary name and renamed
into place (:func:`os.replace`), so readers and a resumed sweep only ever see complete
parts. Rewriting a run replaces its parts, never duplicates them.

Readers such as :mod:`pyarrow.dataset` take a folder's schema from its first file, so
each folder starts with a zero-row part ``part-0-schema.parquet`` (it sorts before every
run part) holding the union of the columns of all parts, each with the widest type seen
(null < bool < int64 < float64 < string). :class:`PartTable` rewrites it, before the run
part that needs it, whenever a new column or a wider type appears. Failed runs therefore
need no placeholder columns, and a column's type never depends on which run finished
first.

A ``runs`` part also records, in its file's key-value metadata under
:data:`INPUTS_KEY`, the input files its run was made from (the topology files:
the path as written in the config -> its sha256 and the file it named), so that
a changed input is found from the parts alone (:mod:`wospp_des.experiment.integrity`).
"""

from __future__ import annotations

import errno
import json
import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wospp_des.experiment.columns import BOOKKEEPING_COLUMNS, METRICS_COLUMNS, TRACES_COLUMNS

__all__ = [
    "BOOKKEEPING_TYPES",
    "ENVIRONMENT_ERRNOS",
    "FILE_MODE",
    "INPUTS_KEY",
    "METRICS_TYPES",
    "SCHEMA_PART",
    "TABLES",
    "TMP_PREFIX",
    "TRACES_TYPES",
    "PartTable",
    "column_types",
    "frame_table",
    "part_name",
    "row_table",
    "stage_part",
    "value_type",
    "widen",
    "write_parquet",
    "write_text",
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

#: Write errors of the file system as a whole (not of one run's data): they stop a sweep.
ENVIRONMENT_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO, errno.ENOENT}
)
_ORDER = (pa.null(), pa.bool_(), pa.int64(), pa.float64(), pa.string())
#: Prefix of the hidden temporary files a write goes through before its rename.
TMP_PREFIX = ".tmp-"
#: Key of a ``runs`` part's file metadata that records its run's input files (JSON).
INPUTS_KEY = b"wospp.inputs"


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
def _file_mode() -> int:
    """Mode of a new file under this process's umask (mkstemp creates files ``0o600``)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


#: Mode of a new file (:func:`tempfile.mkstemp` alone would give ``0o600``).
FILE_MODE = _file_mode()


def _write_atomic(path: Path, write: Any) -> None:
    """Call ``write(file)`` on a fresh temporary file beside ``path``, then rename it.

    The temporary file gets an unpredictable name and is created with ``O_EXCL`` (by
    :func:`tempfile.mkstemp`), so a file or symlink planted at a guessed name is never
    written through; the rename replaces ``path`` itself, never a symlink's target.
    """
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=TMP_PREFIX, suffix=f"-{path.name}")
    tmp = Path(name)
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`_write_atomic`)."""
    data = text.encode("utf-8")
    _write_atomic(path, lambda handle: handle.write(data))


def write_parquet(path: Path, table: pa.Table) -> None:
    """Write ``table`` to ``path`` atomically (see :func:`_write_atomic`)."""
    _write_atomic(path, lambda handle: pq.write_table(table, handle))


def stage_part(folder: str | Path, name: str, table: pa.Table) -> str:
    """Write ``table`` under a hidden temporary name in ``folder``; return that path.

    Pool workers write their run's metrics and trace parts this way and send back only
    the path; the driver then moves the file into place with :meth:`PartTable.adopt`.
    Readers never see a staged file (its name starts with a dot).
    """
    fd, staged = tempfile.mkstemp(dir=folder, prefix=TMP_PREFIX, suffix=f"-part-{name}.parquet")
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as handle:
            pq.write_table(table.replace_schema_metadata(None), handle)
    except BaseException:
        Path(staged).unlink(missing_ok=True)
        raise
    return staged


def part_name(path: Path) -> str:
    """The run id of a part file (``part-<run_id>.parquet``)."""
    return path.name[len("part-") : -len(".parquet")]


class PartTable:
    """One Parquet dataset folder: run parts plus the schema part.

    Parameters
    ----------
    folder
        The dataset folder (created if missing).
    types
        Columns known in advance and their types (kept first, in this order).
    part_schemas
        Schemas of the parts already in the folder; the schema part is widened to hold
        them (it is rebuilt from them when it was lost).
    clean
        Remove stale temporary files. Only a writer holding the directory's lock may
        (their writers are gone); anyone else could delete a live writer's files.
    """

    def __init__(
        self,
        folder: Path,
        types: Mapping[str, pa.DataType],
        *,
        part_schemas: Iterable[pa.Schema] = (),
        clean: bool = False,
    ) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        if clean:
            self.remove_stale()
        self.types: dict[str, pa.DataType] = dict(types)
        schema_path = self.folder / SCHEMA_PART
        schemas = list(part_schemas)
        if schema_path.exists():
            schemas.insert(0, pq.read_schema(schema_path))
        for schema in schemas:
            for f in schema:
                self.types[f.name] = widen(self.types.get(f.name, pa.null()), f.type)
        self._write_schema()

    def remove_stale(self) -> None:
        """Remove the temporary files left in the folder (only its lock's holder may)."""
        for stale in self.folder.glob(f"{TMP_PREFIX}*"):
            stale.unlink(missing_ok=True)

    @property
    def schema(self) -> pa.Schema:
        """The folder's schema: every column seen, with its widest type."""
        return pa.schema([pa.field(k, v) for k, v in self.types.items()])

    def _write_schema(self) -> None:
        write_parquet(self.folder / SCHEMA_PART, self.schema.empty_table())

    def part_path(self, name: str) -> Path:
        """Path of the part file of ``name`` (a run id)."""
        return self.folder / f"part-{name}.parquet"

    def _target(self, schema: pa.Schema) -> pa.Schema:
        """``schema``'s columns with the folder's types, widening the schema part first."""
        changed = False
        for f in schema:
            wider = widen(self.types.get(f.name, pa.null()), f.type)
            if f.name not in self.types or wider != self.types[f.name]:
                self.types[f.name] = wider
                changed = True
        if changed:
            self._write_schema()
        return pa.schema([pa.field(f.name, self.types[f.name]) for f in schema])

    def write(
        self, name: str, table: pa.Table, metadata: Mapping[bytes, bytes] | None = None
    ) -> pa.Table:
        """Write ``table`` as the part of ``name``, widening the schema part first if needed.

        ``metadata`` becomes the file's key-value metadata (e.g. :data:`INPUTS_KEY`).
        Returns the table as written (cast to the folder's types, without metadata).
        """
        target = self._target(table.schema)
        table = table.cast(target)
        write_parquet(
            self.part_path(name),
            table.replace_schema_metadata(dict(metadata) if metadata else None),
        )
        return table.replace_schema_metadata(None)

    def adopt(self, name: str, staged: str | Path) -> None:
        """Move a part written by :func:`stage_part` into place as the part of ``name``.

        The file is renamed as it is when its types are the folder's; otherwise it is
        read, cast and rewritten, so the part equals what :meth:`write` would give.
        """
        staged = Path(staged)
        schema = pq.read_schema(staged)
        target = self._target(schema)
        if schema.remove_metadata().equals(target):
            os.replace(staged, self.part_path(name))
            return
        try:
            self.write(name, pq.read_table(staged))
        finally:
            staged.unlink(missing_ok=True)

    def names(self) -> set[str]:
        """Names (run ids) of the parts present."""
        return {part_name(p) for p in self.folder.glob("part-*.parquet") if p.name != SCHEMA_PART}
