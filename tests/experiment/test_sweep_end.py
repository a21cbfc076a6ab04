"""The end of a sweep reads no part again: the rows it found and wrote are the runs table."""

from __future__ import annotations

import pandas as pd
import pyarrow as pa
import pytest

from wospp_des.cli.run import format_overview
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.store import SCHEMA_PART, RunRows
from wospp_des.experiment.validate import load_config

from helpers.results import write_small


def on_disk(out) -> pd.DataFrame:
    return pd.read_parquet(out / "runs.parquet")


def test_the_runs_table_of_a_sweep_is_the_one_on_disk(tmp_path):
    config = write_small(tmp_path, seeds=3)
    out = tmp_path / "out"
    report = run_experiment(load_config(config), out, workers=1, progress=False)
    pd.testing.assert_frame_equal(report.runs.to_pandas(), on_disk(out))
    # resumed: some runs lost, one whose metrics part is lost (redone: its row rewritten)
    parts = sorted(p for p in (out / "runs.parquet").glob("part-*") if p.name != SCHEMA_PART)
    parts[0].unlink()
    (out / "metrics.parquet" / parts[1].name).unlink()
    grown = write_small(tmp_path, "grown.toml", seeds=4)
    report = run_experiment(load_config(grown), out, workers=2, progress=False)
    assert (report.done, report.skipped) == (4, 4)
    table = report.runs.to_pandas()
    assert table["run_id"].is_unique and len(table) == 8
    pd.testing.assert_frame_equal(table, on_disk(out))
    assert format_overview(out, runs_table=report.runs) == format_overview(out)


@pytest.mark.parametrize("chunk", [1, 3, 64])
def test_rows_of_widening_types_are_read_as_the_dataset_reads_them(tmp_path, monkeypatch, chunk):
    import pyarrow.parquet as pq

    from wospp_des.experiment.parts import PartTable, row_table

    monkeypatch.setattr(RunRows, "CHUNK", chunk)  # chunks of different types to unify
    folder = tmp_path / "runs.parquet"
    table = PartTable(folder, {"run_id": pa.string()})
    rows = RunRows()
    for i, value in enumerate([None, 1, 2.5, True, "x", None, 7]):
        row = {"run_id": f"r{i}", "v": value, f"only{i % 2}": i}
        rows.add(table.write(f"r{i}", row_table(row)))
    rows.add(table.write("r3", row_table({"run_id": "r3", "v": "again", "only1": 9})))
    got = rows.table(table.schema)
    pd.testing.assert_frame_equal(got.to_pandas(), pq.read_table(folder).to_pandas())
    assert got.column("v").to_pylist()[3] == "again"


@pytest.mark.parametrize("n", [0, 1, 3])
def test_no_rows_gives_an_empty_table_of_the_schema(n):
    schema = pa.schema([("run_id", pa.string()), ("v", pa.float64())])
    rows = RunRows([pa.table({"run_id": [f"r{i}"], "v": [float(i)]}) for i in range(n)])
    table = rows.table(schema)
    assert table.schema == schema and table.column("run_id").to_pylist() == [
        f"r{i}" for i in range(n)
    ]


def count_reads(monkeypatch) -> list[str]:
    """Patch the part readers of a scan to note the parts they read."""
    import wospp_des.experiment.integrity as integrity

    read, footer = integrity._read, integrity._footer_ids
    seen: list[str] = []

    def reading(path):
        seen.append(path.name)
        return read(path)

    def footing(path):
        seen.append(path.name)
        return footer(path)

    monkeypatch.setattr(integrity, "_read", reading)
    monkeypatch.setattr(integrity, "_footer_ids", footing)
    return seen


def test_a_finished_sweep_resumes_without_reading_its_parts(tmp_path, monkeypatch):
    from wospp_des.experiment.index import INDEX

    config = load_config(write_small(tmp_path, seeds=3))
    out = tmp_path / "out"
    run_experiment(config, out, workers=1, progress=False)
    assert (out / INDEX).is_file()
    seen = count_reads(monkeypatch)
    report = run_experiment(config, out, workers=1, progress=False)
    assert (report.done, report.skipped) == (0, 6)
    assert seen == []
    pd.testing.assert_frame_equal(report.runs.to_pandas(), on_disk(out))
    # a part rewritten since is read again; so is every part without an index
    part = sorted((out / "metrics.parquet").glob("part-*"))[-1]
    part.write_bytes(part.read_bytes())
    run_experiment(config, out, workers=1, progress=False)
    assert seen == [part.name]
    for damage in ("delete", "garble"):
        seen.clear()
        if damage == "delete":
            (out / INDEX).unlink()
        else:
            (out / INDEX).write_bytes(b"not parquet")
        report = run_experiment(config, out, workers=1, progress=False)
        assert (report.done, len(seen)) == (0, 12)
        pd.testing.assert_frame_equal(report.runs.to_pandas(), on_disk(out))


def test_a_part_damaged_with_its_size_and_time_kept_is_found_by_check(tmp_path):
    import os

    from wospp_des.experiment.store import check_results

    config = load_config(write_small(tmp_path, seeds=2))
    out = tmp_path / "out"
    run_experiment(config, out, workers=1, progress=False)
    part = sorted((out / "runs.parquet").glob("part-*"))[-1]
    stat = part.stat()
    data = bytearray(part.read_bytes())
    data[len(data) // 3 : len(data) // 3 + 40] = b"\xff" * 40
    part.write_bytes(bytes(data))
    os.utime(part, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    # the resume takes it as indexed (it reads nothing); the check reads every part
    assert run_experiment(config, out, workers=1, progress=False).done == 0
    problems = {p.path: p.message for p in check_results(out)}
    assert problems[part].startswith("unreadable")
    assert problems.keys() == {part, out / "metrics.parquet" / part.name}  # now an orphan
