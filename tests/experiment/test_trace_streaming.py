"""Traces written while the run goes: the stored part equals the kept trace.

``run_one`` with a trace folder streams the trace to a staged part in chunks
(:class:`~wospp_des.experiment.one_run.TraceWriter`); these tests compare that part with
the table of the kept trace, check what a failing write does, and that a stored trace
reads back with the in-memory trace's column types.
"""

from __future__ import annotations

import errno

import pandas as pd
import pyarrow.parquet as pq
import pytest

import wospp_des.engine.trace as trace_module
from wospp_des.analysis.load import load_results
from wospp_des.experiment.one_run import run_one
from wospp_des.experiment.parts import TMP_PREFIX, frame_table
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config

from helpers.results import write_small


@pytest.fixture
def small_chunks(monkeypatch):
    monkeypatch.setattr(trace_module, "CHUNK_ROWS", 50)


def _specs(tmp_path, **kwargs):
    return list(load_config(write_small(tmp_path, traces=True, **kwargs)).runs())


def test_a_streamed_part_equals_the_table_of_the_kept_trace(tmp_path, small_chunks):
    for spec in _specs(tmp_path, seeds=2):
        kept = run_one(spec)
        streamed = run_one(spec, str(tmp_path))
        assert isinstance(streamed.trace, str) and isinstance(kept.trace, pd.DataFrame)
        assert streamed.row == {**kept.row, "wall_s": streamed.row["wall_s"]}
        part = pq.ParquetFile(streamed.trace)
        assert part.metadata.num_row_groups > 3, "the trace was not written in chunks"
        assert part.read().equals(frame_table(kept.trace))


def test_stored_traces_read_back_with_the_engine_types(tmp_path, small_chunks):
    config = write_small(tmp_path, traces=True, seeds=1)
    exp = load_config(config)
    run_experiment(exp, tmp_path / "o", workers=1, progress=False)
    stored = load_results(tmp_path / "o").traces
    assert stored is not None
    for spec in exp.runs():
        kept = run_one(spec).trace
        mine = stored[stored["run_id"] == spec.run_id].reset_index(drop=True)
        for column in ("agent", "sender", "wave_initiator"):
            assert mine[column].dtype == kept[column].dtype == "Int64"
        kept = kept.assign(event=kept["event"].astype(str))
        pd.testing.assert_frame_equal(
            mine.astype({"event": str, "run_id": str}), kept.astype({"run_id": str})
        )


def _failing_chunks(monkeypatch, exc: BaseException, after: int = 2) -> None:
    real = pq.ParquetWriter.write_table
    calls = {"n": 0}

    def write_table(self, table, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > after:
            raise exc
        return real(self, table, *args, **kwargs)

    monkeypatch.setattr(pq.ParquetWriter, "write_table", write_table)


def test_a_full_disk_while_streaming_stops_the_sweep(tmp_path, small_chunks, monkeypatch):
    spec = _specs(tmp_path, seeds=1)[0]
    _failing_chunks(monkeypatch, OSError(errno.ENOSPC, "No space left on device"))
    with pytest.raises(OSError) as info:
        run_one(spec, str(tmp_path))
    assert info.value.errno == errno.ENOSPC
    assert not list(tmp_path.glob(f"{TMP_PREFIX}*")), "the staged part was left behind"


def test_a_chunk_that_cannot_be_written_fails_its_run_only(tmp_path, small_chunks, monkeypatch):
    spec = _specs(tmp_path, seeds=1)[0]
    _failing_chunks(monkeypatch, OSError(errno.EFBIG, "File too large"))
    out = run_one(spec, str(tmp_path))
    assert out.row["status"] == "failed" and "File too large" in out.row["error"]
    assert out.trace is None and out.metrics is None
    assert not list(tmp_path.glob(f"{TMP_PREFIX}*"))


def test_the_cli_reports_a_full_disk_while_streaming(tmp_path, small_chunks, monkeypatch, capsys):
    from wospp_des.cli.main import main

    config = write_small(tmp_path, traces=True, seeds=2)
    _failing_chunks(monkeypatch, OSError(errno.ENOSPC, "No space left on device"), after=5)
    out = tmp_path / "o"
    status = main(["run", str(config), "--out", str(out), "--no-progress", "--workers", "1"])
    err = capsys.readouterr().err
    assert status == 1 and "disk full" in err and "Traceback" not in err
    monkeypatch.undo()
    assert main(["run", str(config), "--out", str(out), "--no-progress", "--workers", "1"]) == 0
    assert len(load_results(out).runs) == 4
