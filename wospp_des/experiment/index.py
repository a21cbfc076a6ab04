"""The index of a results directory: what a sweep saw of each part, so a resume reads what changed.

A sweep ends by writing ``DIR/.index.parquet`` (a hidden file, not part of the result
contract; :func:`write_index`): every ``runs`` row it holds, the input record of its
runs part, and the size and modification time (ns) that each of the run's parts had
then. When the directory is opened again, a part whose size and modification time are
still those is taken as it was then, without being read (:func:`scan_indexed`); every
other part -- new, rewritten, moved back, of another size or time -- is read and checked
as ever (:func:`~wospp_des.experiment.integrity.scan_table`). A finished sweep of
thousands of runs then resumes by listing its folders instead of reading every part.

What the index cannot see is a part damaged in place with its size and modification
time kept (bit rot, a copy that restores the times over garbled data): ``wospp check``
reads every part whatever the index says (:func:`~wospp_des.experiment.integrity.check_results`).
An index that is missing, unreadable or holds something else is ignored (every part is
read) and written anew at the end of the sweep; a folder whose schema part cannot be
read is read whole too.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from wospp_des.experiment.integrity import INPUTS_COLUMN, TableScan, scan_table
from wospp_des.experiment.parts import INPUTS_KEY, SCHEMA_PART, TABLES, write_parquet

__all__ = [
    "INDEX",
    "Index",
    "index_tables",
    "part_stats",
    "read_index",
    "scan_indexed",
    "write_index",
]

#: File name of the index in a results directory.
INDEX = ".index.parquet"


def _columns(table: str) -> tuple[str, str]:
    return f"__{table}_size", f"__{table}_mtime_ns"


def part_stats(folder: Path) -> dict[str, tuple[int, int]]:
    """Run id -> (size, modification time in ns) of each regular part file in ``folder``."""
    found: dict[str, tuple[int, int]] = {}
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return found
    for entry in entries:
        name = entry.name
        if not (name.startswith("part-") and name.endswith(".parquet")) or name == SCHEMA_PART:
            continue
        if entry.is_file(follow_symlinks=False):
            st = entry.stat(follow_symlinks=False)
            found[name[len("part-") : -len(".parquet")]] = (st.st_size, st.st_mtime_ns)
    return found


def write_index(root: Path, rows: pa.Table, tables: Iterable[str]) -> None:
    """Write ``root``'s index: ``rows`` (the runs rows, with :data:`INPUTS_COLUMN`) and the
    size and time of each run's part in each of ``tables``."""
    ids = rows.column("run_id").to_pylist()
    for table in tables:
        stats = part_stats(root / f"{table}.parquet")
        size, mtime = _columns(table)
        known = [stats.get(rid) for rid in ids]
        rows = rows.append_column(size, pa.array([k[0] if k else None for k in known], pa.int64()))
        rows = rows.append_column(mtime, pa.array([k[1] if k else None for k in known], pa.int64()))
    write_parquet(root / INDEX, rows)


@dataclass
class Index:
    """A results directory's index, as read (see :func:`read_index`).

    Attributes
    ----------
    rows
        Its table: the runs rows, the input records, the part sizes and times.
    position
        Run id -> its row.
    """

    rows: pa.Table
    position: dict[str, int]

    def stats(self, table: str) -> dict[str, tuple[int, int]]:
        """Run id -> (size, time) its ``table`` part had when the index was written."""
        size, mtime = _columns(table)
        if size not in self.rows.column_names or mtime not in self.rows.column_names:
            return {}
        ids = self.rows.column("run_id").to_pylist()
        sizes = self.rows.column(size).to_pylist()
        times = self.rows.column(mtime).to_pylist()
        return {
            rid: (s, t)
            for rid, s, t in zip(ids, sizes, times, strict=True)
            if s is not None and t is not None
        }


def read_index(root: Path) -> Index | None:
    """``root``'s index, or None if it is missing or unreadable."""
    path = root / INDEX
    try:
        if path.is_symlink() or not path.is_file():
            return None
        rows = pq.ParquetFile(pa.BufferReader(path.read_bytes())).read(use_threads=False)
        ids = rows.column("run_id").to_pylist()
        if INPUTS_COLUMN not in rows.column_names or "status" not in rows.column_names:
            return None
    except Exception:  # pyarrow raises several unrelated types
        return None
    return Index(rows, {rid: i for i, rid in enumerate(ids)})


def scan_indexed(
    folder: Path, table: str, index: Index | None, *, deep: bool = True, keep: bool = False
) -> TableScan:
    """:func:`~wospp_des.experiment.integrity.scan_table`, taking parts unchanged since
    ``index`` was written as they were then (see the module's docstring)."""
    if index is None or not folder.is_dir():
        return scan_table(folder, table, deep=deep, keep=keep)
    try:
        schema = pq.read_schema(folder / SCHEMA_PART)
    except Exception:  # no schema part to stand for the unread parts' schemas
        return scan_table(folder, table, deep=deep, keep=keep)
    then = index.stats(table)
    now = part_stats(folder)
    same = sorted(rid for rid, stat in now.items() if then.get(rid) == stat)
    skip = frozenset(f"part-{rid}.parquet" for rid in same)
    scan = scan_table(folder, table, deep=deep, keep=keep, skip=skip)
    if table == "runs":
        _take_rows(scan, index, same, schema, keep)
    else:
        scan.good.update((rid, schema) for rid in same)
    return scan


def _take_rows(
    scan: TableScan, index: Index, same: list[str], schema: pa.Schema, keep: bool
) -> None:
    """Into ``scan``: the indexed runs rows of the unchanged parts ``same``."""
    rows = index.rows.take(pa.array([index.position[rid] for rid in same], pa.int64()))
    status = rows.column("status").to_pylist()
    hashes = (
        rows.column("config_hash").to_pylist()
        if "config_hash" in rows.column_names
        else [None] * len(same)
    )
    inputs = rows.column(INPUTS_COLUMN).to_pylist()
    for rid, st, h, raw in zip(same, status, hashes, inputs, strict=True):
        scan.rows[rid] = (st, h)
        scan.good[rid] = schema
        if raw is not None:
            scan.record_inputs({INPUTS_KEY: raw.encode()})
    if keep and same:
        stats = [c for c in rows.column_names if c.startswith("__") and c != INPUTS_COLUMN]
        scan.kept.append(rows.drop_columns(stats))


def index_tables(traces: bool) -> tuple[str, ...]:
    """The tables an index records the parts of."""
    return TABLES if traces else TABLES[:2]
