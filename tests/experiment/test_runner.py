"""Running experiments: purity, executors, failures, resume and the results directory."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from wospp_des.errors import ConfigError
from wospp_des.experiment.runner import run_experiment, run_one
from wospp_des.experiment.store import SCHEMA_PART
from wospp_des.experiment.validate import load_config

from helpers.results import small_text

FAILING = """\
[experiment]
name = "failing"
seeds = 2
horizon = 50
allow_import = true

[primitive]
name = "helpers.primitives:Exploding"

[params]
tp_max = 10

[topology]
kind = "random_disc"
n = 5
radius = 1.0

[sweep]
"params.explode" = [true, false]
"""

VOLATILE = ["wall_s", "sim_wall_s"]


def small_config(
    tmp_path: Path, *, seeds: int = 2, losses: str = "[0.0, 0.3]", traces: bool = False
) -> Path:
    path = tmp_path / f"small-{seeds}-{len(losses)}-{traces}.toml"
    path.write_text(small_text(seeds=seeds, losses=losses, traces=traces), encoding="utf-8")
    return path


def read(out: Path, table: str) -> pd.DataFrame:
    """A results table, sorted, without wall-clock columns."""
    df = pd.read_parquet(out / f"{table}.parquet")
    df = df.drop(columns=[c for c in VOLATILE if c in df.columns])
    keys = [c for c in ("run_id", "time", "metric", "agent", "event") if c in df.columns]
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def assert_same_results(a: Path, b: Path, tables=("runs", "metrics")) -> None:
    for table in tables:
        pd.testing.assert_frame_equal(read(a, table), read(b, table))


def test_run_one_is_a_pure_function(tmp_path):
    exp = load_config(small_config(tmp_path, traces=True))
    spec = next(exp.runs())
    a, b = run_one(spec), run_one(spec)
    assert a.ok and a.row["status"] == "ok" and a.row["error"] is None
    for key in VOLATILE:
        a.row.pop(key, None)
        b.row.pop(key, None)
    assert a.row == b.row
    pd.testing.assert_frame_equal(a.metrics, b.metrics)
    pd.testing.assert_frame_equal(a.trace, b.trace)
    assert list(a.metrics.columns) == ["run_id", "time", "metric", "value"]
    assert a.row["seed"] == spec.seed and a.row["channel.p_loss"] == 0.0
    assert "dphi_max_final" in a.row


def test_results_directory_follows_the_contract(tmp_path):
    exp = load_config(small_config(tmp_path, traces=True))
    out = tmp_path / "out"
    report = run_experiment(exp, out, workers=1, progress=False)
    assert (report.total, report.done, report.skipped, report.failed) == (4, 4, 0, 0)
    runs = pd.read_parquet(out / "runs.parquet")
    for col in (
        "run_id",
        "replicate",
        "seed",
        "status",
        "error",
        "wall_s",
        "version",
        "config_hash",
        "channel.p_loss",
        "primitive",
        "params.t_ref",
        "params.tp_max",
        "topology.kind",
        "topology.n",
        "dphi_max_final",
        "time_to_sync",
    ):
        assert col in runs.columns, col
    assert list(runs.columns[:8]) == [
        "run_id",
        "replicate",
        "seed",
        "status",
        "error",
        "wall_s",
        "version",
        "config_hash",
    ]
    assert runs["run_id"].is_unique and len(runs) == 4
    assert set(runs["status"]) == {"ok"}
    assert sorted(runs["run_id"]) == sorted(s.run_id for s in exp.runs())
    metrics = pd.read_parquet(out / "metrics.parquet")
    assert list(metrics.columns) == ["run_id", "time", "metric", "value"]
    assert set(metrics["run_id"]) == set(runs["run_id"])
    traces = pd.read_parquet(out / "traces.parquet")
    assert list(traces.columns) == [
        "run_id",
        "time",
        "agent",
        "event",
        "sender",
        "wave_initiator",
        "wave_start",
    ]
    assert set(traces["run_id"]) == set(runs["run_id"])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["name"] == "small"
    assert manifest["config_hash"] == exp.config_hash
    assert manifest["sweep_keys"] == ["channel.p_loss"]
    assert manifest["n_runs"] == 4
    assert (out / "experiment.toml").read_text() == exp.text
    # one part per run, plus the schema part, and nothing half-written
    names = sorted(p.name for p in (out / "runs.parquet").iterdir())
    assert names[0] == SCHEMA_PART and len(names) == 5
    assert pq.read_table(out / "runs.parquet").num_rows == 4


@pytest.mark.slow
def test_workers_one_and_two_give_identical_results(tmp_path):
    exp = load_config(small_config(tmp_path, seeds=3, losses="[0.0, 0.2, 0.5]"))
    run_experiment(exp, tmp_path / "w1", workers=1, progress=False)
    run_experiment(exp, tmp_path / "w2", workers=2, progress=False)
    assert_same_results(tmp_path / "w1", tmp_path / "w2")


@pytest.mark.slow  # 16-18 s: starting a local Dask cluster
def test_dask_local_cluster_gives_identical_results(tmp_path):
    pytest.importorskip("distributed")
    exp = load_config(small_config(tmp_path, seeds=2, losses="[0.0, 0.5]"))
    run_experiment(exp, tmp_path / "w1", workers=1, progress=False)
    report = run_experiment(exp, tmp_path / "dask", workers=2, executor="dask", progress=False)
    assert report.done == 4 and report.failed == 0
    assert_same_results(tmp_path / "w1", tmp_path / "dask")


@pytest.mark.slow
def test_failed_runs_are_recorded_and_the_sweep_goes_on(tmp_path):
    path = tmp_path / "failing.toml"
    path.write_text(FAILING, encoding="utf-8")
    exp = load_config(path)
    out = tmp_path / "out"
    report = run_experiment(exp, out, workers=2, progress=False)
    assert (report.done, report.failed) == (4, 2)
    runs = pd.read_parquet(out / "runs.parquet")
    assert sorted(runs["status"]) == ["failed", "failed", "ok", "ok"]
    failed = runs[runs["status"] == "failed"]
    assert failed["error"].str.contains("RuntimeError: boom").all()
    assert failed["params.explode"].all()
    ok = runs[runs["status"] == "ok"]
    assert ok["error"].isna().all() and (ok["initiated_total"] > 0).all()
    # the metric columns exist for failed runs too (missing values), with a numeric dtype
    assert failed["initiated_total"].isna().all()
    assert pd.api.types.is_numeric_dtype(runs["initiated_total"])
    metrics = pd.read_parquet(out / "metrics.parquet")
    assert set(metrics["run_id"]) == set(ok["run_id"])


def test_column_types_do_not_depend_on_which_run_finished_first(tmp_path):
    path = tmp_path / "failing.toml"
    path.write_text(FAILING, encoding="utf-8")
    flipped = tmp_path / "flipped.toml"
    flipped.write_text(FAILING.replace("[true, false]", "[false, true]"), encoding="utf-8")
    # workers=1 runs in order: the first finished run failed in one, succeeded in the other
    run_experiment(load_config(path), tmp_path / "a", workers=1, progress=False)
    run_experiment(load_config(flipped), tmp_path / "b", workers=1, progress=False)
    a = pd.read_parquet(tmp_path / "a" / "runs.parquet")
    b = pd.read_parquet(tmp_path / "b" / "runs.parquet")
    assert a.dtypes.sort_index().equals(b.dtypes.sort_index())


def test_rerun_skips_finished_runs(tmp_path):
    exp = load_config(small_config(tmp_path))
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, progress=False)
    before = read(out, "runs")
    again = run_experiment(exp, out, workers=1, progress=False)
    assert (again.done, again.skipped) == (0, 4)
    pd.testing.assert_frame_equal(read(out, "runs"), before)


def test_growing_seeds_and_sweep_resumes_into_the_same_directory(tmp_path):
    out = tmp_path / "out"
    first = run_experiment(load_config(small_config(tmp_path)), out, workers=1, progress=False)
    assert first.done == 4
    grown = load_config(small_config(tmp_path, seeds=3, losses="[0.0, 0.3, 0.6]"))
    second = run_experiment(grown, out, workers=1, progress=False)
    assert (second.done, second.skipped) == (5, 4)
    run_experiment(grown, tmp_path / "fresh", workers=1, progress=False)
    assert_same_results(out, tmp_path / "fresh")
    assert json.loads((out / "manifest.json").read_text())["n_runs"] == 9


def test_unfinished_run_parts_are_replaced_not_duplicated(tmp_path):
    exp = load_config(small_config(tmp_path))
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, progress=False)
    reference = read(out, "metrics")
    # a kill between a run's metrics part and its runs part leaves an orphan metrics part
    victim = next(exp.runs()).run_id
    (out / "runs.parquet" / f"part-{victim}.parquet").unlink()
    (out / "metrics.parquet" / f".tmp-123-part-{victim}.parquet").write_bytes(b"partial")
    report = run_experiment(exp, out, workers=1, progress=False)
    assert (report.done, report.skipped) == (1, 3)
    pd.testing.assert_frame_equal(read(out, "metrics"), reference)
    assert not list((out / "metrics.parquet").glob(".tmp-*"))


def test_retry_failed_redoes_only_failed_runs(tmp_path):
    path = tmp_path / "failing.toml"
    path.write_text(FAILING, encoding="utf-8")
    exp = load_config(path)
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, progress=False)
    report = run_experiment(exp, out, workers=1, progress=False, retry_failed=True)
    assert (report.done, report.failed, report.skipped) == (2, 2, 2)
    assert len(pd.read_parquet(out / "runs.parquet")) == 4


def test_another_config_is_refused_unless_forced(tmp_path):
    out = tmp_path / "out"
    run_experiment(load_config(small_config(tmp_path)), out, workers=1, progress=False)
    other = load_config(small_config(tmp_path, traces=True))
    with pytest.raises(ConfigError, match="another config"):
        run_experiment(other, out, workers=1, progress=False)
    (out / "notes.txt").write_text("keep me")
    (tmp_path / "beside.txt").write_text("keep me too")
    report = run_experiment(other, out, workers=1, progress=False, force=True)
    assert report.done == 4 and report.skipped == 0
    assert (out / "notes.txt").exists() and (tmp_path / "beside.txt").exists()
    runs = pd.read_parquet(out / "runs.parquet")
    assert set(runs["config_hash"]) == {other.config_hash}
    assert (out / "traces.parquet").is_dir()


def test_tables_without_manifest_are_refused(tmp_path):
    out = tmp_path / "out"
    (out / "runs.parquet").mkdir(parents=True)
    foreign = {"run_id": ["r"], "status": ["ok"], "config_hash": ["0123456789abcdef"]}
    pd.DataFrame(foreign).to_parquet(out / "runs.parquet" / "part-r.parquet")
    with pytest.raises(ConfigError, match="no manifest"):
        run_experiment(load_config(small_config(tmp_path)), out, workers=1, progress=False)


def test_bad_execution_options(tmp_path):
    exp = load_config(small_config(tmp_path))
    with pytest.raises(ConfigError, match="--workers"):
        run_experiment(exp, tmp_path / "o", workers=0, progress=False)
    with pytest.raises(ConfigError, match="--executor"):
        run_experiment(exp, tmp_path / "o", executor="slurm", progress=False)
    with pytest.raises(ConfigError, match="--scheduler needs"):
        run_experiment(exp, tmp_path / "o", scheduler="tcp://x:1", progress=False)


def test_single_run_report_carries_the_row(tmp_path):
    exp = load_config(small_config(tmp_path, seeds=1, losses="[0.1]"))
    report = run_experiment(exp, tmp_path / "out", workers=1, progress=False)
    assert report.single is not None and report.single["status"] == "ok"
    again = run_experiment(exp, tmp_path / "out", workers=1, progress=False)
    assert again.single["run_id"] == report.single["run_id"]


def test_store_widens_column_types_across_parts(tmp_path):
    import pyarrow as pa

    from wospp_des.experiment.store import PartTable, frame_table, row_table

    table = PartTable(tmp_path / "t.parquet", {"run_id": pa.string()})
    table.write("b", row_table({"run_id": "b", "leader": None, "x": 1}))
    table.write("a", row_table({"run_id": "a", "leader": 7, "x": 2.5}))
    table.write("c", row_table({"run_id": "c", "leader": "node-3", "y": True}))
    df = pd.read_parquet(tmp_path / "t.parquet").sort_values("run_id").reset_index(drop=True)
    assert list(df.columns) == ["run_id", "leader", "x", "y"]
    assert df["leader"][0] == "7" and pd.isna(df["leader"][1]) and df["leader"][2] == "node-3"
    assert df["x"].dtype == "float64" and df["x"].tolist()[:2] == [2.5, 1.0]
    # node ids Arrow cannot type as one scalar become JSON text
    frame = pd.DataFrame({"agent": [(0, 1), (2, 3)], "event": pd.Categorical(["a", "b"])})
    assert frame_table(frame).to_pylist() == [
        {"agent": "[0, 1]", "event": "a"},
        {"agent": "[2, 3]", "event": "b"},
    ]
