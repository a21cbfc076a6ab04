"""The results directory: Parquet dataset folders that survive a kill at any moment.

Layout of ``DIR`` (the result contract, design brief section 5)::

    DIR/experiment.toml     copy of the config
    DIR/manifest.json       name, config_hash, version, sweep_keys, n_runs, inputs, ...
    DIR/runs.parquet/       one row per run
    DIR/metrics.parquet/    run_id, time, metric, value
    DIR/traces.parquet/     run_id, time, agent, event, sender, wave_initiator, wave_start

Each ``*.parquet`` is a dataset folder of part files, one per run and table, each
written atomically, plus a schema part (:mod:`wospp_des.experiment.parts`). The runs
part is written last: a run is finished when its ``runs`` part (and, if ``ok``, its
``metrics`` part) is there and readable.

A directory also survives what a kill does not do. :meth:`ResultStore.open` takes the
directory's lock (one writer; :mod:`wospp_des.experiment.lock`), reads every part
already there and moves unreadable ones to ``DIR/corrupt/`` (their runs are redone),
rebuilds a lost manifest or schema part from the parts
(:mod:`wospp_des.experiment.integrity`, which also holds what ``wospp check`` reports
and repairs), and refuses input files that changed (the manifest's ``inputs``, and the hashes each
runs part records: :mod:`wospp_des.experiment.inputs`). A part unchanged since the last
sweep ended (its size and time in ``DIR/.index.parquet``, :mod:`wospp_des.experiment.index`)
is taken as it was then instead of being read again.

The names of those modules stay importable from here.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from wospp_des.errors import ConfigError
from wospp_des.experiment.index import INDEX, index_tables, read_index, scan_indexed, write_index
from wospp_des.experiment.inputs import input_changes
from wospp_des.experiment.integrity import (
    CONFIG_COPY,
    CORRUPT,
    INPUTS_COLUMN,
    MANIFEST,
    Problem,
    TableScan,
    check_results,
    move_aside,
    print_warning,
    read_manifest,
    repair_results,
    scan_table,
    with_inputs,
)
from wospp_des.experiment.lock import LOCK_FILE, lock_holder, lock_results
from wospp_des.experiment.parts import (
    BOOKKEEPING_TYPES,
    INPUTS_KEY,
    METRICS_TYPES,
    SCHEMA_PART,
    TABLES,
    TRACES_TYPES,
    PartTable,
    column_types,
    frame_table,
    part_name,
    row_table,
    stage_part,
    value_type,
    widen,
    write_text,
)

__all__ = [
    "BOOKKEEPING_TYPES",
    "METRICS_TYPES",
    "SCHEMA_PART",
    "TABLES",
    "TRACES_TYPES",
    "PartTable",
    "Problem",
    "ResultStore",
    "RunRows",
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


def _refuse_symlinks(root: Path) -> None:
    for name in [*(f"{t}.parquet" for t in TABLES), MANIFEST, CONFIG_COPY, LOCK_FILE, CORRUPT]:
        if (root / name).is_symlink():
            raise ConfigError(
                f"{name} is a symlink; a results directory's entries must be its own "
                "files and folders",
                source=str(root),
            )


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
        scanned = self.scans.get("runs")
        self.rows = RunRows(scanned.kept if scanned is not None else ())
        if scanned is not None:
            scanned.kept = []  # held by self.rows now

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
        warn: Callable[[str], None] = print_warning,
    ) -> ResultStore:
        """Open ``root`` for a sweep, refusing results of another config or other inputs.

        Takes the directory's lock (:func:`lock_results`), checks every part already
        there (:func:`scan_table`) and moves unreadable ones to ``root/corrupt/``
        (their runs are then redone), and rebuilds a lost manifest or schema part from
        the parts when they all belong to this config. Input files are compared with
        the hashes the manifest records and with those the runs parts record
        (:func:`~wospp_des.experiment.inputs.input_changes`): a manifest that was lost
        or is corrupt does not hide a changed file.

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
            moved = move_aside(root, root / MANIFEST)
            warn(f"{exc}; moved it to {moved.relative_to(root)} and rebuilt it from the parts")
            existing = None
        has_tables = any((root / f"{t}.parquet").exists() for t in TABLES)
        index = read_index(root)
        runs_scan = scan_indexed(root / "runs.parquet", "runs", index, keep=True)
        new_hash = manifest["config_hash"]
        inputs = dict(manifest.get("inputs") or {})
        current = dict(inputs)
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
        if conflict is None:
            # from the parts themselves, whatever happened to the manifest
            changes = input_changes(runs_scan.inputs, current)
            conflict = changes[0][1] if changes else None
        if conflict is not None:
            if not force:
                raise ConfigError(
                    f"{conflict}: use another --out, or --force to delete those results "
                    "and start again",
                    source=str(root),
                )
            clear(root)
            runs_scan = TableScan()
            index = None
            inputs = dict(manifest.get("inputs") or {})
        write_text(root / CONFIG_COPY, config_text)
        record = dict(manifest)
        if inputs:
            record["inputs"] = inputs
        write_text(root / MANIFEST, json.dumps(record, indent=2) + "\n")
        scans = {"runs": runs_scan}
        for t in TABLES[1:]:
            scans[t] = scan_indexed(root / f"{t}.parquet", t, index, deep=False)
        for scan in scans.values():
            for path, why in scan.bad:
                moved = move_aside(root, path)
                what = "the run is redone" if path.name != SCHEMA_PART else "it is rebuilt"
                warn(f"{path}: {why}; moved to {moved.relative_to(root)}, {what}")
                scan.rows.pop(part_name(path), None)
        return cls(root, run_types, traces=traces, scans=scans, clean=True)

    def close(self) -> None:
        """Write the directory's index (:mod:`~wospp_des.experiment.index`), release the lock.

        The index is left as it was if it cannot be written (a full disk): an index is
        only ever a shortcut, and a stale one costs the reading of the parts it misses.
        The temporary files workers killed in the middle of a run left behind are
        removed first (the sweep's workers are gone by then).
        """
        if self._lock is None:
            return
        try:
            for table in (self.runs, self.metrics, self.traces):
                if table is not None:
                    table.remove_stale()
            schema = self.runs.schema.append(pa.field(INPUTS_COLUMN, pa.string()))
            write_index(self.root, self.rows.table(schema), index_tables(self.traces is not None))
        except (OSError, pa.ArrowException):
            pass
        finally:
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
        inputs: Mapping[str, Mapping[str, str]] | None = None,
    ) -> None:
        """Store one finished run: trace and metrics parts first, the runs part last.

        ``metrics`` and ``trace`` are frames, or paths of parts staged by a worker
        (:func:`stage_part`). ``inputs`` (the input files of the run: path as written ->
        ``sha256`` and ``file``) is recorded in the runs part's metadata
        (:data:`~wospp_des.experiment.parts.INPUTS_KEY`).
        """
        if trace is not None and self.traces is not None:
            _put(self.traces, run_id, trace)
        if metrics is not None:
            _put(self.metrics, run_id, metrics)
        record = json.dumps(inputs, sort_keys=True) if inputs else None
        metadata = {INPUTS_KEY: record.encode()} if record is not None else None
        self.rows.add(with_inputs(self.runs.write(run_id, row_table(row), metadata), record))

    def runs_table(self) -> pa.Table:
        """Every ``runs`` row of the directory, found or written, as the dataset reads it.

        The rows read when the directory was opened and those written since
        (:class:`RunRows`): the table ``pyarrow.parquet.read_table(DIR/runs.parquet)``
        would give, without reading the parts again.
        """
        return self.rows.table(self.runs.schema)

    def read_run(self, run_id: str) -> dict[str, Any]:
        """The ``runs`` row of one run as a dict."""
        frame = pd.read_parquet(self.runs.part_path(run_id))
        return {str(k): v for k, v in frame.iloc[0].items()}


class RunRows:
    """The ``runs`` rows of a sweep: those found when its directory opened, those written since.

    One-row tables, gathered into chunks of :attr:`CHUNK` rows as they come, so that
    the end of a sweep has every row at hand without reading a part again; a run
    written twice keeps its last row.

    Parameters
    ----------
    tables
        One-row tables already there (from :func:`scan_table` with ``keep``).
    """

    #: Rows gathered into one chunk (a one-row table costs some 50 KB of Arrow buffers;
    #: a chunk of 64 rows little more than one of them).
    CHUNK = 64

    def __init__(self, tables: Iterable[pa.Table] = ()) -> None:
        self._chunks: list[pa.Table] = []
        self._rows: list[pa.Table] = []
        for table in tables:
            self.add(table)

    def add(self, table: pa.Table) -> None:
        """Add a run's row (a one-row table)."""
        self._rows.append(table)
        if len(self._rows) >= self.CHUNK:
            self._chunks.append(_concat(self._rows))
            self._rows = []

    def table(self, schema: pa.Schema) -> pa.Table:
        """The rows sorted by run id (as the parts are), one per run, with ``schema``'s types."""
        whole = _conform(_concat([*self._chunks, *self._rows]), schema)
        ids = whole.column("run_id").to_pylist()
        last = {rid: i for i, rid in enumerate(ids)}
        return whole.take(pa.array(sorted(last.values(), key=lambda i: ids[i]), pa.int64()))


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with exactly the columns of ``schema``, of its types (missing ones null)."""
    columns = [
        table.column(f.name).cast(f.type)
        if f.name in table.column_names
        else pa.nulls(table.num_rows, f.type)
        for f in schema
    ]
    return pa.Table.from_arrays(columns, schema=schema)


def _concat(tables: list[pa.Table]) -> pa.Table:
    """Tables of rows of one folder as one (columns unified, each of its widest type)."""
    if not tables:
        return pa.table({"run_id": pa.array([], pa.string())})
    try:
        return pa.concat_tables(tables, promote_options="permissive").combine_chunks()
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        types: dict[str, pa.DataType] = {}
        for table in tables:
            for f in table.schema:
                types[f.name] = widen(types.get(f.name, pa.null()), f.type)
        schema = pa.schema([pa.field(k, v) for k, v in types.items()])
        return pa.concat_tables([_conform(t, schema) for t in tables]).combine_chunks()


def _put(table: PartTable, run_id: str, data: pd.DataFrame | str) -> None:
    if isinstance(data, str | Path):
        table.adopt(run_id, data)
    else:
        table.write(run_id, frame_table(data))


def clear(root: str | Path) -> None:
    """Remove the results of ``root``: its tables, manifest, config copy and index, nothing else."""
    root = Path(root)
    for name in [f"{t}.parquet" for t in TABLES] + [MANIFEST, CONFIG_COPY, INDEX]:
        path = root / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()


# -- checking and repairing --------------------------------------------------------------
