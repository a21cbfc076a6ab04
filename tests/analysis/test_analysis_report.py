"""Loading results directories, writing reports and the ``wospp report`` command.

The results directories here are hand-built in the shape of the result contract
(design brief, section 5) with ``pandas.to_parquet``; no simulation runs.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wospp_des.analysis import Results, load_results, write_report
from wospp_des.cli.report import register_cli
from wospp_des.errors import ConfigError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REPO_ROOT = Path(__file__).resolve().parents[2]


def write_results_dir(
    folder: Path,
    sweep: dict[str, list],
    *,
    replicates: int = 3,
    failed_runs: int = 0,
    manifest: bool = True,
    as_dataset: bool = False,
) -> Path:
    """Write a contract-shaped results directory of a size-estimation-like sweep."""
    rng = np.random.default_rng(7)
    fixed = {"primitive": "size_estimation", "params.t_ref": 5, "topology.kind": "random_disc"}
    defaults = {"channel.p_loss": 0.0, "topology.n": 50, "params.tp_max": 1000}
    keys = list(sweep)
    runs, metrics = [], []
    points = list(itertools.product(*(sweep[key] for key in keys)))
    run_id = 0
    for point in points:
        params = {**defaults, **dict(zip(keys, point, strict=True))}
        for replicate in range(replicates + failed_runs):
            failed = replicate >= replicates
            n = params["topology.n"]
            level = n * (0.8 - 0.5 * params["channel.p_loss"] + params["params.tp_max"] / 1e4)
            n_est = level + rng.normal(0.0, 0.5)
            sync = 500.0 + 1000.0 * params["channel.p_loss"] + rng.normal(0.0, 10.0)
            runs.append(
                {
                    "run_id": f"r{run_id:04d}",
                    "replicate": replicate,
                    "seed": 1000 + replicate,
                    "status": "failed" if failed else "ok",
                    "error": "ValueError: boom" if failed else None,
                    "wall_s": 0.1,
                    "version": "0.1.0",
                    "config_hash": "abc123",
                    **fixed,
                    **params,
                    "n_est_mean": np.nan if failed else n_est,
                    "n_est_std": np.nan if failed else 0.5,
                    "n_true": n,
                    # Some runs never synchronise.
                    "time_to_sync": np.nan if failed or replicate == 2 else sync,
                }
            )
            if not failed:
                for time in range(0, 501, 100):
                    value = level * (1.0 - np.exp(-time / 150.0)) + rng.normal(0.0, 0.3)
                    metrics.append((f"r{run_id:04d}", time, "n_est", value))
                    metrics.append((f"r{run_id:04d}", time, "dphi_max", 3.0 * np.exp(-time / 80)))
            run_id += 1
    runs_frame = pd.DataFrame(runs)
    metrics_frame = pd.DataFrame(metrics, columns=["run_id", "time", "metric", "value"])
    folder.mkdir(parents=True, exist_ok=True)
    if as_dataset:
        runs_frame.to_parquet(folder / "runs.parquet", partition_cols=["status"])
        metrics_frame.to_parquet(folder / "metrics.parquet", partition_cols=["metric"])
    else:
        runs_frame.to_parquet(folder / "runs.parquet")
        metrics_frame.to_parquet(folder / "metrics.parquet")
    if manifest:
        document = {"name": "size-test", "config_hash": "abc123", "version": "0.1.0"}
        document["sweep_keys"] = keys
        (folder / "manifest.json").write_text(json.dumps(document))
    return folder


def _assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert len(data) > 1000, path
    assert data[:8] == PNG_SIGNATURE, path


# --- load ---------------------------------------------------------------------------


def test_load_results_reads_tables_and_manifest(tmp_path):
    folder = write_results_dir(tmp_path / "res", {"channel.p_loss": [0.0, 0.5]}, failed_runs=1)
    results = load_results(folder)
    assert isinstance(results, Results)
    assert len(results.runs) == 2 * 4
    assert set(results.metrics.columns) >= {"run_id", "time", "metric", "value"}
    assert results.traces is None
    assert results.sweep_keys == ("channel.p_loss",)
    assert results.manifest["name"] == "size-test"
    assert results.name == "size-test"
    assert results.fixed_parameters == {
        "primitive": "size_estimation",
        "params.t_ref": 5,
        "topology.kind": "random_disc",
        "topology.n": 50,
        "params.tp_max": 1000,
    }


def test_load_results_infers_sweep_keys_without_manifest(tmp_path):
    sweep = {"topology.n": [10, 20], "params.tp_max": [100, 200]}
    folder = write_results_dir(tmp_path / "res", sweep, manifest=False)
    results = load_results(folder)
    assert results.manifest == {}
    assert set(results.sweep_keys) == {"topology.n", "params.tp_max"}
    assert results.name == "res"


def test_load_results_reads_dataset_folders_and_traces(tmp_path):
    folder = write_results_dir(tmp_path / "res", {"channel.p_loss": [0.0, 0.5]}, as_dataset=True)
    traces = pd.DataFrame(
        {
            "run_id": ["r0000"],
            "time": [1],
            "agent": [0],
            "event": ["broadcast"],
            "sender": [-1],
            "wave_initiator": [0],
            "wave_start": [1],
        }
    )
    traces.to_parquet(folder / "traces.parquet")
    results = load_results(folder)
    assert (folder / "runs.parquet").is_dir()
    assert sorted(results.runs["status"].unique()) == ["ok"]
    assert not isinstance(results.metrics["metric"].dtype, pd.CategoricalDtype)
    assert results.traces is not None and len(results.traces) == 1


def test_load_results_errors_name_folder_and_file(tmp_path):
    with pytest.raises(ConfigError, match="no such folder"):
        load_results(tmp_path / "absent")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match=r"empty: not a results directory: missing runs\.parquet"):
        load_results(empty)
    pd.DataFrame({"run_id": [1], "status": ["ok"]}).to_parquet(empty / "runs.parquet")
    with pytest.raises(ConfigError, match=r"missing metrics\.parquet"):
        load_results(empty)
    pd.DataFrame({"run_id": [1], "time": [0]}).to_parquet(empty / "metrics.parquet")
    with pytest.raises(ConfigError, match=r"metrics\.parquet: missing column\(s\) metric, value"):
        load_results(empty)
    (empty / "metrics.parquet").write_text("not parquet")
    with pytest.raises(ConfigError, match=r"metrics\.parquet: cannot read Parquet"):
        load_results(empty)


def test_load_results_rejects_a_malformed_manifest(tmp_path):
    folder = write_results_dir(tmp_path / "res", {"channel.p_loss": [0.0]})
    (folder / "manifest.json").write_text("{not json")
    with pytest.raises(ConfigError, match=r"manifest\.json"):
        load_results(folder)


# --- report -------------------------------------------------------------------------


def test_report_on_a_full_sweep_writes_every_figure(tmp_path):
    sweep = {"channel.p_loss": [0.0, 0.5], "topology.n": [10, 20], "params.tp_max": [100, 200]}
    folder = write_results_dir(tmp_path / "res", sweep, failed_runs=1)
    written = write_report(folder, tmp_path / "report")
    names = {path.name for path in written}
    assert written[-1].name == "report.md"
    expected = {
        "report.md",
        "summary.csv",
        "series_n_est.png",
        "series_n_est.csv",
        "series_dphi_max.png",
        "resilience_n_est_mean.png",
        "resilience_time_to_sync.png",
        "size_deviation_channel-p_loss-0.png",
        "size_deviation_channel-p_loss-0-5.png",
        "convergence_time_to_sync_vs_topology-n.png",
        "convergence_time_to_sync_vs_params-tp_max.png",
    }
    assert expected <= names
    assert "resilience_n_true.png" not in names  # ground truth is not a resilience metric
    for path in written:
        assert path.is_file()
        if path.suffix == ".png":
            _assert_png(path)
    report = (tmp_path / "report" / "report.md").read_text()
    for path in written:
        if path.suffix == ".png":
            assert f"({path.name})" in report
    assert "| channel.p_loss | topology.n | params.tp_max | runs | n_est_mean |" in report
    assert "## Resilience to signal loss" in report
    assert "| metric | topology.n | params.tp_max | baseline runs |" in report
    assert "## Size estimation error (paper figure 9)" in report
    assert "| N (rows) / tp_max (steps) | 100 | 200 |" in report
    assert "## Failed runs" in report
    assert "ValueError: boom" in report
    assert "primitive=size_estimation" in report  # fixed parameters in captions
    assert "never reached the condition" in report
    assert "mean and interval are over the runs that reached it" in report
    summary = pd.read_csv(tmp_path / "report" / "summary.csv")
    lossless = summary[(summary["metric"] == "n_est_mean") & (summary["channel.p_loss"] == 0.0)]
    assert (lossless["n"] == 3).all()  # the failed run per point is left out


def test_report_on_a_one_point_sweep(tmp_path):
    folder = write_results_dir(tmp_path / "res", {"channel.p_loss": [0.0]}, replicates=1)
    written = write_report(folder, tmp_path / "out")
    names = {path.name for path in written}
    assert {"report.md", "summary.csv", "series_n_est.png"} <= names
    assert not any(name.startswith(("resilience_", "size_", "convergence_")) for name in names)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Summary metrics" in report
    assert "| channel.p_loss | runs | n_est_mean |" in report


def test_report_without_runs_that_succeeded(tmp_path):
    sweep = {"channel.p_loss": [0.0, 0.5]}
    folder = write_results_dir(tmp_path / "res", sweep, replicates=0, failed_runs=2)
    assert load_results(folder).metrics.empty
    written = write_report(folder, tmp_path / "out")
    assert [path.name for path in written] == ["report.md"]
    text = written[0].read_text()
    assert "no run has status ok" in text
    assert "## Failed runs" in text


def test_report_thins_many_lines_and_says_so(tmp_path):
    folder = write_results_dir(tmp_path / "res", {"topology.n": list(range(10, 60, 10))})
    written = write_report(folder, tmp_path / "out", max_lines=3)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "Showing 3 of 5 parameter points" in report
    names = {path.name for path in written}
    assert {
        "size_deviation_vs_topology-n.png",
        "convergence_time_to_sync_vs_topology-n.png",
    } <= names
    assert "## Size estimation error" in report


def test_report_rejects_a_bad_level(tmp_path):
    folder = write_results_dir(tmp_path / "res", {"channel.p_loss": [0.0]})
    with pytest.raises(ConfigError, match="level"):
        write_report(folder, tmp_path / "out", level=95)


# --- command line and imports -------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wospp")
    register_cli(parser.add_subparsers(dest="command"))
    return parser


def test_report_command(tmp_path, capsys):
    folder = write_results_dir(tmp_path / "res", {"channel.p_loss": [0.0]}, replicates=2)
    args = _parser().parse_args(["report", str(folder), "-o", str(tmp_path / "out")])
    assert args.func(args) == 0
    assert (tmp_path / "out" / "report.md").is_file()
    assert capsys.readouterr().out.strip().endswith("report.md")
    default = _parser().parse_args(["report", str(folder)])
    assert default.func(default) == 0
    assert (folder / "report" / "report.md").is_file()


def test_report_command_on_a_folder_that_is_not_a_results_dir(tmp_path):
    args = _parser().parse_args(["report", str(tmp_path), "-o", str(tmp_path / "out")])
    with pytest.raises(ConfigError, match=r"missing runs\.parquet"):
        args.func(args)
