"""Resuming into a damaged results directory: bad parts, a lost manifest or schema part.

Every test damages a finished sweep the way a full disk, a bad copy or a careless hand
would, reruns (``wospp run`` in a subprocess, so the exit status and standard error are
the user's), and compares the tables with an undisturbed sweep's.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from wospp_des.analysis.load import ResultsWarning, load_results
from wospp_des.cli.run import format_overview
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.store import SCHEMA_PART, check_results
from wospp_des.experiment.validate import load_config

from helpers.results import assert_same_results, wospp, write_small


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An undisturbed sweep (traces on) and its config."""
    folder = tmp_path_factory.mktemp("reference")
    config = write_small(folder, seeds=3, traces=True)
    run_experiment(load_config(config), folder / "whole", workers=1, progress=False)
    return config, folder / "whole"


def damaged_copy(reference, tmp_path: Path) -> tuple[Path, Path]:
    """A copy of the reference sweep, to damage."""
    import shutil

    config, whole = reference
    out = tmp_path / "out"
    shutil.copytree(whole, out)
    return config, out


def parts(out: Path, table: str) -> list[Path]:
    return sorted(
        p for p in (out / f"{table}.parquet").glob("part-*.parquet") if p.name != SCHEMA_PART
    )


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def garble(path: Path) -> None:
    """Overwrite the middle of a file (its data pages), keeping its size and footer."""
    data = bytearray(path.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 40] = b"\xff" * 40
    path.write_bytes(bytes(data))


def assert_clean_exit(proc, code: int = 0) -> None:
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    ("table", "damage"),
    [("runs", truncate), ("metrics", truncate), ("runs", garble), ("traces", truncate)],
)
def test_a_bad_part_is_moved_aside_and_its_run_redone(reference, tmp_path, table, damage):
    config, out = damaged_copy(reference, tmp_path)
    victim = parts(out, table)[2]
    original = victim.read_bytes()
    damage(victim)
    proc = wospp("run", str(config), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(proc)
    assert victim.name in proc.stderr and "corrupt" in proc.stderr
    assert "1 done now, 5 already there" in proc.stdout
    kept = out / "corrupt" / f"{table}.parquet" / victim.name
    assert kept.is_file() and kept.read_bytes() != original  # kept as it was found
    assert_same_results(out, reference[1], tables=("runs", "metrics", "traces"))
    assert check_results(out) == []


def test_retry_failed_works_with_a_bad_part(reference, tmp_path):
    config, out = damaged_copy(reference, tmp_path)
    truncate(parts(out, "runs")[0])
    proc = wospp(
        "run", str(config), "--out", str(out), "--workers", "1", "--no-progress", "--retry-failed"
    )
    assert_clean_exit(proc)
    assert "1 done now" in proc.stdout
    assert_same_results(out, reference[1])


def test_load_results_and_the_overview_skip_a_bad_part_with_a_warning(reference, tmp_path):
    _, out = damaged_copy(reference, tmp_path)
    victim = parts(out, "runs")[1]
    truncate(victim)
    garbled = parts(out, "metrics")[3]
    garble(garbled)
    with pytest.warns(ResultsWarning) as record:
        res = load_results(out)
    messages = " ".join(str(w.message) for w in record)
    assert victim.name in messages and garbled.name in messages
    whole = load_results(reference[1])
    assert len(res.runs) == len(whole.runs) - 1
    assert victim.name[5:-8] not in set(res.runs["run_id"])
    assert set(res.runs.columns) == set(whole.runs.columns)
    # the metrics of the garbled part are missing, every other row is there
    assert 0 < len(whole.metrics) - len(res.metrics) < len(whole.metrics) / 3
    with pytest.warns(ResultsWarning):
        assert "mean ± sd" in format_overview(out)


@pytest.mark.slow
def test_report_verb_skips_a_bad_part(reference, tmp_path):
    pytest.importorskip("matplotlib")
    _, out = damaged_copy(reference, tmp_path)
    victim = parts(out, "metrics")[0]
    truncate(victim)
    proc = wospp("report", str(out), "--out", str(tmp_path / "report"))
    assert_clean_exit(proc)
    assert "wospp: warning" in proc.stderr and victim.name in proc.stderr
    assert (tmp_path / "report" / "report.md").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["delete", "garble"])
def test_a_lost_manifest_is_rebuilt_from_the_parts(reference, tmp_path, damage):
    _, out = damaged_copy(reference, tmp_path)
    manifest = out / "manifest.json"
    expected = json.loads(manifest.read_text())
    if damage == "delete":
        manifest.unlink()
    else:
        manifest.write_text("{not json")
    (parts(out, "runs")[4]).unlink()  # and one run to redo
    grown = write_small(tmp_path, "grown.toml", seeds=4, traces=True)
    proc = wospp("run", str(grown), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(proc)
    assert "--force" not in proc.stderr
    assert "manifest.json" in proc.stderr
    assert "3 done now, 5 already there" in proc.stdout
    rebuilt = json.loads(manifest.read_text())
    assert rebuilt["config_hash"] == expected["config_hash"] and rebuilt["n_runs"] == 8
    if damage == "garble":
        assert (out / "corrupt" / "manifest.json").read_text() == "{not json"
    whole = tmp_path / "whole4"
    run_experiment(load_config(grown), whole, workers=1, progress=False)
    assert_same_results(out, whole, tables=("runs", "metrics", "traces"))


def test_another_configs_parts_without_manifest_name_its_hash(reference, tmp_path):
    _, out = damaged_copy(reference, tmp_path)
    (out / "manifest.json").unlink()
    other = write_small(tmp_path, "other.toml", seeds=3, traces=False)
    proc = wospp("run", str(other), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(proc, 2)
    theirs = load_config(reference[0]).config_hash
    assert theirs in proc.stderr and "another --out" in proc.stderr
    assert "--force to delete those results" in proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["delete", "garble"])
def test_a_lost_schema_part_is_rebuilt_from_the_parts(reference, tmp_path, damage):
    config, out = damaged_copy(reference, tmp_path)
    for table in ("runs", "metrics", "traces"):
        schema = out / f"{table}.parquet" / SCHEMA_PART
        if damage == "delete":
            schema.unlink()
        else:
            truncate(schema)
    proc = wospp("run", str(config), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(proc)
    assert "6 already there" in proc.stdout
    # the summary columns of runs are back (the schema part gives the dataset's columns)
    assert_same_results(out, reference[1], tables=("runs", "metrics", "traces"))


@pytest.mark.slow
def test_check_finds_each_problem_and_repair_lets_a_rerun_redo_the_runs(reference, tmp_path):
    config, out = damaged_copy(reference, tmp_path)
    assert wospp("check", str(out)).returncode == 0
    bad_runs, bad_metrics = parts(out, "runs")[0], parts(out, "metrics")[1]
    truncate(bad_runs)
    garble(bad_metrics)
    (out / "manifest.json").unlink()
    (out / "traces.parquet" / SCHEMA_PART).unlink()
    orphan = parts(out, "runs")[5]
    orphan.unlink()  # its metrics and traces parts are now orphans
    (out / "metrics.parquet" / ".tmp-1-part-x.parquet").write_bytes(b"partial")
    proc = wospp("check", str(out))
    assert_clean_exit(proc, 1)
    for name in (
        bad_runs.name,
        bad_metrics.name,
        "manifest.json",
        f"traces.parquet/{SCHEMA_PART}",
        f"metrics.parquet/{orphan.name}",
        ".tmp-1-part-x.parquet",
    ):
        assert name in proc.stdout, name
    repaired = wospp("check", str(out), "--repair")
    assert_clean_exit(repaired)
    assert wospp("check", str(out)).returncode == 0
    assert (out / "corrupt" / "runs.parquet" / bad_runs.name).is_file()
    rerun = wospp("run", str(config), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(rerun)
    assert "3 done now, 3 already there" in rerun.stdout
    assert_same_results(out, reference[1], tables=("runs", "metrics", "traces"))


def test_check_of_a_folder_that_is_no_results_directory_exits_2(tmp_path):
    proc = wospp("check", str(tmp_path))
    assert_clean_exit(proc, 2)
    assert "not a results directory" in proc.stderr


def test_duplicate_rows_are_found(reference, tmp_path):
    _, out = damaged_copy(reference, tmp_path)
    first, second = parts(out, "metrics")[:2]
    copy = first.with_name("part-0000000000000000.parquet")
    copy.write_bytes(first.read_bytes())  # the same run's rows under another name
    second.write_bytes(first.read_bytes())
    proc = wospp("check", str(out))
    assert_clean_exit(proc, 1)
    assert copy.name in proc.stdout and second.name in proc.stdout
    assert "another run" in proc.stdout


def test_reading_a_folder_part_by_part_reads_what_the_dataset_reads(reference):
    from wospp_des.analysis.load import _read_parts

    for table in ("runs", "metrics"):
        whole = pd.read_parquet(reference[1] / f"{table}.parquet")
        one_by_one = _read_parts(reference[1] / f"{table}.parquet")
        pd.testing.assert_frame_equal(
            read_sorted(one_by_one), read_sorted(whole), check_dtype=False
        )


def read_sorted(df: pd.DataFrame) -> pd.DataFrame:
    keys = [c for c in ("run_id", "time", "metric") if c in df.columns]
    return df.sort_values(keys).reset_index(drop=True)


def test_a_sweep_finishing_during_a_check_gives_no_false_problems(reference, tmp_path, monkeypatch):
    import os

    import wospp_des.experiment.integrity as integrity
    from wospp_des.experiment.lock import lock_results

    _, out = damaged_copy(reference, tmp_path)
    # a sweep in the middle of storing one run: its metrics and trace parts are there,
    # its runs part (written last) not yet
    last = parts(out, "runs")[-1]
    held = last.read_bytes()
    last.unlink()
    lock = lock_results(out)
    scan = integrity.scan_table

    def scan_then_finish(folder, table):
        found = scan(folder, table)
        if table == "runs" and not last.exists():  # the sweep finishes between two scans
            last.write_bytes(held)
            os.close(lock)
        return found

    monkeypatch.setattr(integrity, "scan_table", scan_then_finish)
    try:
        assert check_results(out) == []
    finally:
        if not last.exists():
            os.close(lock)
    monkeypatch.setattr(integrity, "scan_table", scan)
    assert check_results(out) == []  # and it is clean now
