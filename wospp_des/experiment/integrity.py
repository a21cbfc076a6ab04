"""Integrity of a results directory: checking its parts, setting bad ones aside, rebuilding.

Every part is read back (:func:`scan_table`); an unreadable one, or one holding rows of
another run, is moved to ``DIR/corrupt/`` (:func:`move_aside`; never deleted, and its
run is redone). A lost schema part or manifest is rebuilt from the parts. A resumed
sweep does this when it opens the directory
(:meth:`wospp_des.experiment.store.ResultStore.open`); :func:`check_results` and
:func:`repair_results` do it for ``wospp check``. The manifest is read here
(:func:`read_manifest`), since a check starts from it.

The input files a results directory was made from are checked from the parts too, not
only from the manifest: each ``runs`` part records the hashes of its run's input files
(:mod:`~wospp_des.experiment.inputs`), which :func:`scan_table` gathers and
:func:`~wospp_des.experiment.inputs.input_changes` compares with the files -- so a lost or rebuilt manifest does not
let results of a changed graph file mix with the old ones. Parts written before parts
recorded their inputs record nothing and are not checked this way (the manifest's
``inputs`` still are).
"""

from __future__ import annotations

import json
import os
import sys
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from wospp_des.errors import ConfigError
from wospp_des.experiment.inputs import hash_files, input_changes, recorded_inputs
from wospp_des.experiment.lock import LOCK_FILE, lock_holder, lock_results
from wospp_des.experiment.parts import (
    BOOKKEEPING_TYPES,
    INPUTS_KEY,
    METRICS_TYPES,
    SCHEMA_PART,
    TABLES,
    TMP_PREFIX,
    TRACES_TYPES,
    PartTable,
    part_name,
    write_text,
)

__all__ = [
    "CONFIG_COPY",
    "CORRUPT",
    "MANIFEST",
    "Problem",
    "TableScan",
    "check_results",
    "move_aside",
    "print_warning",
    "read_manifest",
    "repair_results",
    "scan_table",
]

#: File name of the manifest in a results directory.
MANIFEST = "manifest.json"
#: File name of the copy of the config in a results directory.
CONFIG_COPY = "experiment.toml"
#: Folder of a results directory that bad parts are moved to.
CORRUPT = "corrupt"


def read_manifest(root: str | Path) -> dict[str, Any] | None:
    """``root/manifest.json`` as a dict, or None if absent.

    Raises
    ------
    ConfigError
        The manifest exists but is not a JSON object.
    """
    path = Path(root) / MANIFEST
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read manifest: {exc}", source=str(path)) from None
    if not isinstance(manifest, dict):
        raise ConfigError("manifest must be a JSON object", source=str(path))
    return manifest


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
    inputs
        For ``runs``: input path as written in the config -> sha256 -> how many runs
        parts record that hash for it.
    input_files
        For ``runs``: input path as written -> the file it named (as recorded).
    kept
        For ``runs`` scanned with ``keep``: the rows read (one-row tables, with the
        raw input record in an :data:`INPUTS_COLUMN` column).
    """

    good: dict[str, pa.Schema] = field(default_factory=dict)
    bad: list[tuple[Path, str]] = field(default_factory=list)
    rows: dict[str, tuple[Any, Any]] = field(default_factory=dict)
    schema_ok: bool = True
    inputs: dict[str, dict[str, int]] = field(default_factory=dict)
    input_files: dict[str, str] = field(default_factory=dict)
    kept: list[pa.Table] = field(default_factory=list)

    def record_inputs(self, metadata: Mapping[bytes, bytes] | None) -> None:
        """Count the input hashes a runs part records (nothing if it records none)."""
        for written, record in recorded_inputs(metadata).items():
            counts = self.inputs.setdefault(written, {})
            counts[record["sha256"]] = counts.get(record["sha256"], 0) + 1
            if "file" in record:
                self.input_files.setdefault(written, record["file"])


#: Column of kept ``runs`` rows holding the input record of their part (JSON text).
INPUTS_COLUMN = "__inputs"


def with_inputs(row: pa.Table, inputs: str | None) -> pa.Table:
    """A one-row ``runs`` table with its part's input record (:data:`INPUTS_COLUMN`)."""
    return row.append_column(INPUTS_COLUMN, pa.array([inputs], pa.string()))


def _read(path: Path) -> pa.Table:
    """A (small) part read whole: its bytes at once, decoded without threads.

    Several times faster for a part of one row than :func:`pyarrow.parquet.read_table`,
    whose dataset machinery and thread pool cost more than the part's data.
    """
    return pq.ParquetFile(pa.BufferReader(path.read_bytes())).read(use_threads=False)


def _footer_ids(path: Path) -> tuple[pa.Schema, set[Any] | None, int]:
    """Schema, run ids (from the footer's statistics) and rows of a part; its data unread.

    The ids are read from the ``run_id`` column only when a row group has no statistics.
    """
    part = pq.ParquetFile(path)
    schema = part.schema_arrow
    meta = part.metadata
    if "run_id" not in schema.names:
        return schema, None, meta.num_rows
    column = schema.get_field_index("run_id")
    ids: set[Any] = set()
    for i in range(meta.num_row_groups):
        stats = meta.row_group(i).column(column).statistics
        if meta.row_group(i).num_rows == 0:
            continue
        if stats is None or not stats.has_min_max or stats.null_count:
            return schema, set(part.read(columns=["run_id"]).column(0).to_pylist()), meta.num_rows
        ids.update((stats.min, stats.max))
    return schema, ids, meta.num_rows


def _check_part(table: str, path: Path, scan: TableScan, *, deep: bool, keep: bool) -> None:
    """Check one part into ``scan`` (see :func:`scan_table` for what is read)."""
    name = part_name(path)
    if path.is_symlink() or not path.is_file():
        scan.bad.append((path, "not a regular file"))
        return
    try:
        if table == "traces":
            schema = pq.ParquetFile(path).schema_arrow
        elif table == "metrics" and not deep:
            schema, ids, rows = _footer_ids(path)
            if ids is None or (rows and ids != {name}):
                scan.bad.append((path, f"holds rows of another run than {name}"))
                return
        else:
            data = _read(path)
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
                scan.record_inputs(data.schema.metadata)
                if keep:
                    raw = (data.schema.metadata or {}).get(INPUTS_KEY)
                    kept = data.replace_schema_metadata(None)
                    scan.kept.append(with_inputs(kept, raw.decode() if raw else None))
            elif ids is None or (data.num_rows and ids != {name}):
                scan.bad.append((path, f"holds rows of another run than {name}"))
                return
    except Exception as exc:  # pyarrow raises several unrelated types
        scan.bad.append((path, f"unreadable ({type(exc).__name__}: {' '.join(str(exc).split())})"))
        return
    scan.good[name] = schema


def scan_table(
    folder: Path,
    table: str,
    *,
    deep: bool = True,
    keep: bool = False,
    skip: frozenset[str] = frozenset(),
) -> TableScan:
    """Check every part of one table folder (see :class:`TableScan`).

    Every ``runs`` part is read whole. A ``metrics`` part is too when ``deep`` (what
    ``wospp check`` does); otherwise (a resumed sweep) only its footer is, which holds
    its schema and the statistics that say whose rows it holds: a truncated part is
    found, a garbled data page only by ``wospp check``. A ``traces`` part, which can be
    large, is checked by its footer. ``keep`` keeps the ``runs`` rows read
    (:attr:`TableScan.kept`). Parts named in ``skip`` are left out (see
    :mod:`~wospp_des.experiment.index`).
    """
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
    with os.scandir(folder) as entries:
        names = sorted(e.name for e in entries if e.name.startswith("part-"))
    for entry in names:
        if entry != SCHEMA_PART and entry.endswith(".parquet") and entry not in skip:
            _check_part(table, folder / entry, scan, deep=deep, keep=keep)
    return scan


def move_aside(root: Path, path: Path) -> Path:
    """Move ``path`` (a part or the manifest of ``root``) to ``root/corrupt/``; never delete.

    Returns the new path (``corrupt/<table>/<name>``, with a numeric suffix if taken).
    """
    rel = path.relative_to(root)
    dest_dir = root / CORRUPT / rel.parent
    dest_dir.mkdir(parents=True, exist_ok=True)
    dest = dest_dir / rel.name
    k = 1
    while dest.exists() or dest.is_symlink():
        dest = dest_dir / f"{rel.name}.{k}"
        k += 1
    os.rename(path, dest)
    return dest


def print_warning(message: str) -> None:
    """Say ``message`` on standard error (the default ``warn`` of a repair or a sweep)."""
    print(f"wospp: warning: {message}", file=sys.stderr)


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
    every metrics or trace part its run, that the runs belong to the manifest's config
    and were made from the input files there now
    (:func:`~wospp_des.experiment.inputs.input_changes`), and that no
    entry is a symlink and no temporary file is left over.

    While another process holds the directory's lock (a sweep is writing), temporary
    files and parts without their run are expected and not reported; the lock is read
    before the parts are and again after, so a sweep finishing during the check gives
    no false problems. ``locked`` says that the caller holds the lock itself.

    Raises
    ------
    ConfigError
        ``root`` is not a results directory (neither ``manifest.json`` nor
        ``runs.parquet``).
    """
    root = Path(root)
    if not root.is_dir() or not ((root / MANIFEST).exists() or (root / "runs.parquet").exists()):
        raise ConfigError(
            "not a results directory (no manifest.json, no runs.parquet)", source=str(root)
        )
    problems: list[Problem] = []
    for name in [*(f"{t}.parquet" for t in TABLES), MANIFEST, CONFIG_COPY, LOCK_FILE, CORRUPT]:
        if (root / name).is_symlink():
            problems.append(Problem(root / name, "is a symlink", None))
    if problems:
        return problems
    manifest = None
    try:
        manifest = read_manifest(root)
        if manifest is None:
            problems.append(Problem(root / MANIFEST, "missing", "manifest"))
    except ConfigError as exc:
        problems.append(Problem(root / MANIFEST, f"unreadable ({exc})", "move"))
        problems.append(Problem(root / MANIFEST, "missing", "manifest"))
    # Who holds the lock is read before the scan and again after it: a sweep that
    # finishes (or starts) while the parts are read leaves parts without their run in
    # the scan, which are not problems when a sweep was writing at either moment.
    writing = not locked and lock_holder(root) is not None
    scans = {t: scan_table(root / f"{t}.parquet", t) for t in TABLES}
    writing = writing or (not locked and lock_holder(root) is not None)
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
            for tmp in sorted(folder.glob(f"{TMP_PREFIX}*")):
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
    runs_scan = scans["runs"]
    for _, why in input_changes(runs_scan.inputs, hash_files(runs_scan.input_files)):
        problems.append(
            Problem(
                root / "runs.parquet",
                f"{why}: rerun the config into another --out, or with --force",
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


def repair_results(root: str | Path, warn: Callable[[str], None] = print_warning) -> list[Problem]:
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
                    config = tomllib.loads((root / CONFIG_COPY).read_text(encoding="utf-8"))
                    name = str(config.get("experiment", {}).get("name") or name)
                except (OSError, ValueError):
                    pass
                record = {"name": name, "config_hash": hashes.pop(), "version": __version__}
                write_text(root / MANIFEST, json.dumps(record, indent=2) + "\n")
                warn(f"{root / MANIFEST}: rebuilt from the runs parts")
    finally:
        os.close(lock)
    return check_results(root)
