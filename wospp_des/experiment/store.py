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
when its ``runs`` part (and, if ``ok``, its ``metrics`` part) is there and readable. Rewriting a run (a resumed sweep redoing an unfinished
run) replaces its parts, never duplicates them.

Readers such as :mod:`pyarrow.dataset` take a folder's schema from its first file, so
each folder starts with a zero-row part ``part-0-schema.parquet`` (it sorts before every
run part) holding the union of the columns of all parts, each with the widest type seen
(null < bool < int64 < float64 < string). It is rewritten, before the run part that
needs it, whenever a new column or a wider type appears. Failed runs therefore need no
placeholder columns, and a column's type never depends on which run finished first.

A directory also survives what a kill does not do. :meth:`ResultStore.open` takes the
directory's lock (one writer; ``DIR/.lock``), reads every part already there and
moves unreadable ones to ``DIR/corrupt/`` (their runs are redone), rebuilds a lost
manifest or schema part from the parts, and refuses input files that changed
(the manifest's ``inputs``). :func:`check_results` and :func:`repair_results` do the
same for ``wospp check``.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import sys
import tempfile
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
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
    "Problem",
    "ResultStore",
    "TableScan",
    "check_results",
    "column_types",
    "lock_holder",
    "lock_results",
    "move_aside",
    "repair_results",
    "scan_table",
    "stage_part",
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
_LOCK = ".lock"
_CORRUPT = "corrupt"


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


_MODE = _file_mode()


def _write_atomic(path: Path, write: Any) -> None:
    """Call ``write(file)`` on a fresh temporary file beside ``path``, then rename it.

    The temporary file gets an unpredictable name and is created with ``O_EXCL`` (by
    :func:`tempfile.mkstemp`), so a file or symlink planted at a guessed name is never
    written through; the rename replaces ``path`` itself, never a symlink's target.
    """
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=_TMP_PREFIX, suffix=f"-{path.name}")
    tmp = Path(name)
    try:
        os.fchmod(fd, _MODE)
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_text(path: Path, text: str) -> None:
    data = text.encode("utf-8")
    _write_atomic(path, lambda handle: handle.write(data))


def _write_parquet(path: Path, table: pa.Table) -> None:
    _write_atomic(path, lambda handle: pq.write_table(table, handle))


def stage_part(folder: str | Path, name: str, table: pa.Table) -> str:
    """Write ``table`` under a hidden temporary name in ``folder``; return that path.

    Pool workers write their run's metrics and trace parts this way and send back only
    the path; the driver then moves the file into place with :meth:`PartTable.adopt`.
    Readers never see a staged file (its name starts with a dot).
    """
    fd, staged = tempfile.mkstemp(dir=folder, prefix=_TMP_PREFIX, suffix=f"-part-{name}.parquet")
    try:
        os.fchmod(fd, _MODE)
        with os.fdopen(fd, "wb") as handle:
            pq.write_table(table.replace_schema_metadata(None), handle)
    except BaseException:
        Path(staged).unlink(missing_ok=True)
        raise
    return staged


@dataclass
class TableScan:
    """The parts of one table folder, each checked.

    Attributes
    ----------
    good
        Readable part name (run id) -> its schema.
    bad
        Unreadable parts and why (path, reason).
    rows
        For ``runs``: run id -> ``(status, config_hash)`` of its readable part.
    schema_ok
        False when the schema part exists but cannot be read.
    """

    good: dict[str, pa.Schema] = field(default_factory=dict)
    bad: list[tuple[Path, str]] = field(default_factory=list)
    rows: dict[str, tuple[Any, Any]] = field(default_factory=dict)
    schema_ok: bool = True


def _part_name(path: Path) -> str:
    return path.name[len("part-") : -len(".parquet")]


def _check_part(table: str, path: Path, scan: TableScan) -> None:
    """Read one part (``runs`` and ``metrics`` fully, ``traces`` its footer) into ``scan``."""
    name = _part_name(path)
    if path.is_symlink() or not path.is_file():
        scan.bad.append((path, "not a regular file"))
        return
    try:
        if table == "traces":
            schema = pq.ParquetFile(path).schema_arrow
        else:
            data = pq.read_table(path)
            schema = data.schema
            ids = set(data.column("run_id").to_pylist()) if "run_id" in data.column_names else None
            if table == "runs":
                if data.num_rows != 1 or ids != {name}:
                    scan.bad.append((path, f"does not hold exactly the row of run {name}"))
                    return
                row = data.select(
                    [c for c in ("status", "config_hash") if c in data.column_names]
                ).to_pylist()[0]
                scan.rows[name] = (row.get("status"), row.get("config_hash"))
            elif ids is None or (data.num_rows and ids != {name}):
                scan.bad.append((path, f"holds rows of another run than {name}"))
                return
    except Exception as exc:  # pyarrow raises several unrelated types
        scan.bad.append((path, f"unreadable ({type(exc).__name__}: {' '.join(str(exc).split())})"))
        return
    scan.good[name] = schema


def scan_table(folder: Path, table: str) -> TableScan:
    """Check every part of one table folder (see :class:`TableScan`)."""
    scan = TableScan()
    if not folder.is_dir():
        return scan
    schema_path = folder / SCHEMA_PART
    if schema_path.exists():
        try:
            if schema_path.is_symlink():
                raise OSError("a symlink")
            pq.read_schema(schema_path)
        except Exception as exc:
            scan.schema_ok = False
            scan.bad.append((schema_path, f"unreadable schema part ({type(exc).__name__})"))
    for path in sorted(folder.glob("part-*.parquet")):
        if path.name != SCHEMA_PART:
            _check_part(table, path, scan)
    return scan


def move_aside(root: Path, path: Path) -> Path:
    """Move ``path`` (a part or the manifest of ``root``) to ``root/corrupt/``; never delete.

    Returns the new path (``corrupt/<table>/<name>``, with a numeric suffix if taken).
    """
    rel = path.relative_to(root)
    dest_dir = root / _CORRUPT / rel.parent
    dest_dir.mkdir(parents=True, exist_ok=True)
    dest = dest_dir / rel.name
    k = 1
    while dest.exists() or dest.is_symlink():
        dest = dest_dir / f"{rel.name}.{k}"
        k += 1
    os.rename(path, dest)
    return dest


def _warn(message: str) -> None:
    print(f"wospp: warning: {message}", file=sys.stderr)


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
            for stale in self.folder.glob(f"{_TMP_PREFIX}*"):
                stale.unlink()
        self.types: dict[str, pa.DataType] = dict(types)
        schema_path = self.folder / SCHEMA_PART
        schemas = list(part_schemas)
        if schema_path.exists():
            schemas.insert(0, pq.read_schema(schema_path))
        for schema in schemas:
            for f in schema:
                self.types[f.name] = widen(self.types.get(f.name, pa.null()), f.type)
        self._write_schema()

    @property
    def schema(self) -> pa.Schema:
        """The folder's schema: every column seen, with its widest type."""
        return pa.schema([pa.field(k, v) for k, v in self.types.items()])

    def _write_schema(self) -> None:
        _write_parquet(self.folder / SCHEMA_PART, self.schema.empty_table())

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

    def write(self, name: str, table: pa.Table) -> None:
        """Write ``table`` as the part of ``name``, widening the schema part first if needed."""
        target = self._target(table.schema)
        table = table.cast(target).replace_schema_metadata(None)
        _write_parquet(self.part_path(name), table)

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
        return {_part_name(p) for p in self.folder.glob("part-*.parquet") if p.name != SCHEMA_PART}


def _refuse_symlinks(root: Path) -> None:
    for name in [*(f"{t}.parquet" for t in TABLES), _MANIFEST, _CONFIG_COPY, _LOCK, _CORRUPT]:
        if (root / name).is_symlink():
            raise ConfigError(
                f"{name} is a symlink; a results directory's entries must be its own "
                "files and folders",
                source=str(root),
            )


def lock_results(root: Path) -> int:
    """Take the advisory lock of ``root`` (``flock`` on ``root/.lock``); return its fd.

    One writer per results directory: the lock is held for a whole sweep (or a repair)
    and released when the descriptor is closed, also when the process is killed. The
    file holds the holder's pid, for the refusal message.

    Raises
    ------
    ConfigError
        Another process holds the lock, or the lock file cannot be opened.
    """
    path = root / _LOCK
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        fd = os.open(path, flags, _MODE)
    except OSError as exc:
        raise ConfigError(
            f"cannot open lock file {_LOCK}: {exc.strerror}", source=str(root)
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
        os.close(fd)
        raise ConfigError(
            f"another wospp process (pid {holder}) is writing to this results directory; "
            "wait for it to finish, or use another --out",
            source=str(root),
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    return fd


def lock_holder(root: str | Path) -> str | None:
    """The pid holding ``root``'s lock, or None if nobody does (the lock is not taken)."""
    path = Path(root) / _LOCK
    if not path.is_file() or path.is_symlink():
        return None
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


class ResultStore:
    """A results directory being written by a sweep.

    Use :meth:`open`; then :meth:`completed` for the runs to skip, :meth:`write` for
    each finished run, and :meth:`close` (or a ``with`` block) to release the lock.

    Parameters
    ----------
    root
        The directory.
    run_types
        Known columns of ``runs`` after the bookkeeping ones (the parameters) and their
        types.
    traces
        Whether runs carry traces (creates ``traces.parquet``).
    scans
        The checked parts of each table (:func:`scan_table`), bad ones already moved aside.
    clean
        Remove stale temporary files (the caller holds the lock).
    """

    def __init__(
        self,
        root: Path,
        run_types: Mapping[str, pa.DataType],
        *,
        traces: bool,
        scans: Mapping[str, TableScan] | None = None,
        clean: bool = False,
    ) -> None:
        self.root = Path(root)
        self.scans = dict(scans) if scans is not None else {}

        def table(name: str, types: Mapping[str, pa.DataType]) -> PartTable:
            scan = self.scans.get(name)
            schemas = scan.good.values() if scan is not None else ()
            return PartTable(
                self.root / f"{name}.parquet", types, part_schemas=schemas, clean=clean
            )

        self.runs = table("runs", {**BOOKKEEPING_TYPES, **run_types})
        self.metrics = table("metrics", METRICS_TYPES)
        self.traces = table("traces", TRACES_TYPES) if traces else None
        self._lock: int | None = None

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
        warn: Callable[[str], None] = _warn,
    ) -> ResultStore:
        """Open ``root`` for a sweep, refusing results of another config or other inputs.

        Takes the directory's lock (:func:`lock_results`), checks every part already
        there (:func:`scan_table`) and moves unreadable ones to ``root/corrupt/``
        (their runs are then redone), and rebuilds a lost manifest or schema part from
        the parts when they all belong to this config.

        Parameters
        ----------
        root
            The results directory (created if missing).
        manifest
            The sweep's manifest; its ``config_hash`` must match the one in ``root``,
            and the files of its ``inputs`` (path -> sha256) must not have changed.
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
        warn
            Called with a message for each part moved aside or file rebuilt.

        Raises
        ------
        ConfigError
            ``root`` is a file or one of its entries a symlink, another process writes
            to it, or it holds results of another config or of changed input files and
            ``force`` is false.
        """
        root = Path(root)
        if root.exists() and not root.is_dir():
            raise ConfigError("results directory is a file", source=str(root))
        root.mkdir(parents=True, exist_ok=True)
        _refuse_symlinks(root)
        lock = lock_results(root)
        try:
            store = cls._open_locked(
                root, manifest, config_text, run_types, traces=traces, force=force, warn=warn
            )
        except BaseException:
            os.close(lock)
            raise
        store._lock = lock
        return store

    @classmethod
    def _open_locked(
        cls,
        root: Path,
        manifest: Mapping[str, Any],
        config_text: str,
        run_types: Mapping[str, pa.DataType],
        *,
        traces: bool,
        force: bool,
        warn: Callable[[str], None],
    ) -> ResultStore:
        try:
            existing = read_manifest(root)
        except ConfigError as exc:
            moved = move_aside(root, root / _MANIFEST)
            warn(f"{exc}; moved it to {moved.relative_to(root)} and rebuilt it from the parts")
            existing = None
        has_tables = any((root / f"{t}.parquet").exists() for t in TABLES)
        runs_scan = scan_table(root / "runs.parquet", "runs")
        new_hash = manifest["config_hash"]
        inputs = dict(manifest.get("inputs") or {})
        conflict = None
        if existing is not None and existing.get("config_hash") != new_hash:
            conflict = (
                f"holds results of another config (experiment {existing.get('name')!r}, "
                f"config_hash {existing.get('config_hash')}; this config has {new_hash})"
            )
        elif existing is None and has_tables:
            hashes = {h for _, h in runs_scan.rows.values()}
            if hashes - {new_hash}:
                others = ", ".join(sorted(str(h) for h in hashes - {new_hash}))
                conflict = (
                    f"has no manifest.json and its runs parts hold results of another config "
                    f"(config_hash {others}; this config has {new_hash})"
                )
            elif runs_scan.rows:
                warn(
                    f"{root}: manifest.json was missing; rebuilt it from the "
                    f"{len(runs_scan.rows)} runs part(s), all of config_hash {new_hash}"
                )
        elif existing is not None:
            old_inputs = existing.get("inputs")
            old_inputs = old_inputs if isinstance(old_inputs, dict) else {}
            changed = [p for p in inputs if p in old_inputs and old_inputs[p] != inputs[p]]
            if changed:
                conflict = (
                    f"input file {changed[0]} changed since these results were made "
                    f"(sha256 {str(old_inputs[changed[0]])[:12]}... now {inputs[changed[0]][:12]}...)"
                )
            inputs = {**old_inputs, **inputs}
        if conflict is not None:
            if not force:
                raise ConfigError(
                    f"{conflict}: use another --out, or --force to delete those results "
                    "and start again",
                    source=str(root),
                )
            clear(root)
            runs_scan = TableScan()
            inputs = dict(manifest.get("inputs") or {})
        _write_text(root / _CONFIG_COPY, config_text)
        record = dict(manifest)
        if inputs:
            record["inputs"] = inputs
        _write_text(root / _MANIFEST, json.dumps(record, indent=2) + "\n")
        scans = {"runs": runs_scan}
        for t in TABLES[1:]:
            scans[t] = scan_table(root / f"{t}.parquet", t)
        for scan in scans.values():
            for path, why in scan.bad:
                moved = move_aside(root, path)
                what = "the run is redone" if path.name != SCHEMA_PART else "it is rebuilt"
                warn(f"{path}: {why}; moved to {moved.relative_to(root)}, {what}")
                scan.rows.pop(_part_name(path), None)
        return cls(root, run_types, traces=traces, scans=scans, clean=True)

    def close(self) -> None:
        """Release the directory's lock."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def completed(self, *, retry_failed: bool = False) -> set[str]:
        """Run ids finished and intact (only the ``ok`` ones if ``retry_failed``).

        A run is finished when its ``runs`` part is readable and, for an ``ok`` run, its
        ``metrics`` part (and ``traces`` part, when the sweep keeps traces) too.
        """
        runs = self.scans.get("runs")
        if runs is None:  # a store made without open(): trust the parts present
            return self.runs.names()
        metrics = self.scans["metrics"].good
        traces = self.scans["traces"].good if self.traces is not None else None
        done = set()
        for rid, (status, _) in runs.rows.items():
            if status != "ok":
                if not retry_failed:
                    done.add(rid)
            elif rid in metrics and (traces is None or rid in traces):
                done.add(rid)
        return done

    def write(
        self,
        run_id: str,
        row: Mapping[str, Any],
        metrics: pd.DataFrame | str | None,
        trace: pd.DataFrame | str | None,
    ) -> None:
        """Store one finished run: trace and metrics parts first, the runs part last.

        ``metrics`` and ``trace`` are frames, or paths of parts staged by a worker
        (:func:`stage_part`).
        """
        if trace is not None and self.traces is not None:
            _put(self.traces, run_id, trace)
        if metrics is not None:
            _put(self.metrics, run_id, metrics)
        self.runs.write(run_id, row_table(row))

    def read_run(self, run_id: str) -> dict[str, Any]:
        """The ``runs`` row of one run as a dict."""
        frame = pd.read_parquet(self.runs.part_path(run_id))
        return frame.iloc[0].to_dict()


def _put(table: PartTable, run_id: str, data: pd.DataFrame | str) -> None:
    if isinstance(data, str | Path):
        table.adopt(run_id, data)
    else:
        table.write(run_id, frame_table(data))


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


# -- checking and repairing --------------------------------------------------------------
@dataclass(frozen=True)
class Problem:
    """One thing wrong with a results directory.

    Attributes
    ----------
    path
        The file or folder concerned.
    message
        What is wrong.
    fix
        What :func:`repair_results` does about it: ``"move"`` (to ``corrupt/``, the run
        is then redone by a rerun), ``"remove"`` (a stale temporary file),
        ``"schema"`` (rebuild the schema part), ``"manifest"`` (rebuild the manifest),
        or None (it cannot: the message says what to do).
    """

    path: Path
    message: str
    fix: str | None


_BASE_TYPES: Mapping[str, Mapping[str, pa.DataType]] = {
    "runs": BOOKKEEPING_TYPES,
    "metrics": METRICS_TYPES,
    "traces": TRACES_TYPES,
}


def check_results(root: str | Path, *, locked: bool = False) -> list[Problem]:
    """Everything wrong with results directory ``root``, without changing anything.

    Checks the manifest, each table's schema part, that every part is readable and
    holds only its own run, that every ``ok`` run has its metrics (and trace) part and
    every metrics or trace part its run, that the runs belong to the manifest's config,
    and that no entry is a symlink and no temporary file is left over.

    While another process holds the directory's lock (a sweep is writing), temporary
    files and parts without their run are expected and not reported; ``locked`` says
    that the caller holds the lock itself.

    Raises
    ------
    ConfigError
        ``root`` is not a results directory (neither ``manifest.json`` nor
        ``runs.parquet``).
    """
    root = Path(root)
    if not root.is_dir() or not ((root / _MANIFEST).exists() or (root / "runs.parquet").exists()):
        raise ConfigError(
            "not a results directory (no manifest.json, no runs.parquet)", source=str(root)
        )
    problems: list[Problem] = []
    for name in [*(f"{t}.parquet" for t in TABLES), _MANIFEST, _CONFIG_COPY, _LOCK, _CORRUPT]:
        if (root / name).is_symlink():
            problems.append(Problem(root / name, "is a symlink", None))
    if problems:
        return problems
    manifest = None
    try:
        manifest = read_manifest(root)
        if manifest is None:
            problems.append(Problem(root / _MANIFEST, "missing", "manifest"))
    except ConfigError as exc:
        problems.append(Problem(root / _MANIFEST, f"unreadable ({exc})", "move"))
        problems.append(Problem(root / _MANIFEST, "missing", "manifest"))
    scans = {t: scan_table(root / f"{t}.parquet", t) for t in TABLES}
    writing = not locked and lock_holder(root) is not None
    for t, scan in scans.items():
        folder = root / f"{t}.parquet"
        if not folder.exists():
            if t != "traces":
                problems.append(Problem(folder, "missing", "schema"))
            continue
        for path, why in scan.bad:
            problems.append(Problem(path, why, "move"))
        if not (folder / SCHEMA_PART).exists():
            problems.append(Problem(folder / SCHEMA_PART, "schema part missing", "schema"))
        if not writing:
            for tmp in sorted(folder.glob(f"{_TMP_PREFIX}*")):
                problems.append(Problem(tmp, "stale temporary file", "remove"))
    runs = scans["runs"].rows
    hashes = {h for _, h in runs.values()}
    expected = manifest.get("config_hash") if manifest else None
    if expected is not None:
        for rid, (_, h) in sorted(runs.items()):
            if h != expected:
                problems.append(
                    Problem(
                        root / "runs.parquet" / f"part-{rid}.parquet",
                        f"run of another config (config_hash {h}; the manifest has {expected})",
                        None,
                    )
                )
    elif len(hashes) > 1:
        problems.append(
            Problem(
                root / "runs.parquet",
                f"runs of several configs ({', '.join(sorted(map(str, hashes)))}); "
                "cannot rebuild the manifest",
                None,
            )
        )
    paired = ["metrics"] + (["traces"] if (root / "traces.parquet").is_dir() else [])
    for t in paired:
        good = scans[t].good
        for rid, (status, _) in sorted(runs.items()):
            if status == "ok" and rid not in good:
                problems.append(
                    Problem(
                        root / "runs.parquet" / f"part-{rid}.parquet",
                        f"ok run without a readable {t} part",
                        "move",
                    )
                )
        if not writing:
            for rid in sorted(set(good) - set(runs)):
                problems.append(
                    Problem(
                        root / f"{t}.parquet" / f"part-{rid}.parquet",
                        "part of an unfinished run (no runs part)",
                        "move",
                    )
                )
    return problems


def repair_results(root: str | Path, warn: Callable[[str], None] = _warn) -> list[Problem]:
    """Repair what :func:`check_results` finds; return the problems left.

    Holding the directory's lock, moves bad, unpaired and orphan parts to
    ``root/corrupt/`` (never deletes them; a rerun of the sweep redoes their runs),
    removes stale temporary files, and rebuilds the schema parts and a lost manifest
    from the parts (a rebuilt manifest has ``name``, ``config_hash`` and ``version``; a
    rerun of the config writes it in full).

    Raises
    ------
    ConfigError
        Not a results directory, or another process is writing to it.
    """
    root = Path(root)
    problems = check_results(root)
    if any(p.message == "is a symlink" for p in problems):
        return problems
    lock = lock_results(root)
    try:
        for _ in range(len(TABLES) + 1):  # moving a runs part aside orphans its other parts
            todo = [p for p in check_results(root, locked=True) if p.fix in ("move", "remove")]
            if not todo:
                break
            for p in todo:
                if not (p.path.exists() or p.path.is_symlink()):
                    continue
                if p.fix == "remove":
                    p.path.unlink()
                    warn(f"{p.path}: {p.message}; removed")
                else:
                    dest = move_aside(root, p.path)
                    warn(f"{p.path}: {p.message}; moved to {dest.relative_to(root)}")
        for t in TABLES:
            folder = root / f"{t}.parquet"
            if t == "traces" and not folder.is_dir():
                continue
            scan = scan_table(folder, t)
            if not scan.schema_ok:
                move_aside(root, folder / SCHEMA_PART)
            existed = (folder / SCHEMA_PART).exists()
            PartTable(folder, _BASE_TYPES[t], part_schemas=scan.good.values(), clean=True)
            if not existed:
                warn(f"{folder / SCHEMA_PART}: rebuilt from {len(scan.good)} part(s)")
        if read_manifest(root) is None:
            hashes = {h for _, h in scan_table(root / "runs.parquet", "runs").rows.values()}
            if len(hashes) == 1:
                from wospp_des.version import __version__

                name = root.name
                try:
                    config = tomllib.loads((root / _CONFIG_COPY).read_text(encoding="utf-8"))
                    name = str(config.get("experiment", {}).get("name") or name)
                except (OSError, ValueError):
                    pass
                record = {"name": name, "config_hash": hashes.pop(), "version": __version__}
                _write_text(root / _MANIFEST, json.dumps(record, indent=2) + "\n")
                warn(f"{root / _MANIFEST}: rebuilt from the runs parts")
    finally:
        os.close(lock)
    return check_results(root)
