"""What a results directory belongs to: its input files, one writer, no planted symlinks."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config

from helpers.results import assert_same_results, subprocess_env, wospp, write_small

TOPOLOGIES = Path(__file__).resolve().parents[2] / "topologies"


def graph_config(tmp_path: Path, seeds: int) -> Path:
    """A sweep on a graph file beside the config (a path relative to the config's folder)."""
    graph = tmp_path / "net" / "g.edgelist"
    if not graph.exists():
        graph.parent.mkdir()
        graph.write_text((TOPOLOGIES / "grid_5x5_lossy.edgelist").read_text())
    topology = 'kind = "edgelist"\npath = "net/g.edgelist"'
    return write_small(tmp_path, f"graph-{seeds}.toml", seeds=seeds, topology=topology)


def assert_clean_exit(proc, code: int = 0) -> None:
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_manifest_records_the_hash_of_every_input_file(tmp_path):
    config = graph_config(tmp_path, 2)
    run_experiment(load_config(config), tmp_path / "out", workers=1, progress=False)
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    digest = hashlib.sha256((tmp_path / "net" / "g.edgelist").read_bytes()).hexdigest()
    assert manifest["inputs"] == {"net/g.edgelist": digest}


@pytest.mark.slow
def test_a_changed_topology_file_is_refused(tmp_path):
    out = tmp_path / "out"
    first = graph_config(tmp_path, 2)
    assert_clean_exit(
        wospp("run", str(first), "--out", str(out), "--workers", "1", "--no-progress")
    )
    before = (out / "runs.parquet").stat().st_mtime_ns, sorted(os.listdir(out / "runs.parquet"))
    graph = tmp_path / "net" / "g.edgelist"
    lines = graph.read_text().splitlines()
    graph.write_text("\n".join(line for line in lines if not line.startswith("0 ")) + "\n")
    grown = graph_config(tmp_path, 3)
    cmd = ["run", str(grown), "--out", str(out), "--workers", "1", "--no-progress"]
    proc = wospp(*cmd)
    assert_clean_exit(proc, 2)
    assert "net/g.edgelist" in proc.stderr and "changed" in proc.stderr
    assert "another --out" in proc.stderr and "--force" in proc.stderr
    assert sorted(os.listdir(out / "runs.parquet")) == before[1]  # nothing was run
    # another --out gives the new graph's results; --force replaces the old ones
    assert_clean_exit(wospp(*cmd[:3], str(tmp_path / "new"), *cmd[4:]))
    assert_clean_exit(wospp(*cmd, "--force"))
    assert_same_results(out, tmp_path / "new")


def test_an_unchanged_topology_file_resumes(tmp_path):
    out = tmp_path / "out"
    run_experiment(load_config(graph_config(tmp_path, 2)), out, workers=1, progress=False)
    grown = load_config(graph_config(tmp_path, 3))
    report = run_experiment(grown, out, workers=1, progress=False)
    assert (report.done, report.skipped) == (2, 4)


@pytest.mark.slow
def test_a_second_writer_is_refused_while_the_first_holds_the_lock(tmp_path):
    config = write_small(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time\n"
            f"fd = os.open({str(out / '.lock')!r}, os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\n"
            "os.write(fd, f'{os.getpid()}\\n'.encode())\n"
            "print('locked', flush=True)\n"
            "time.sleep(120)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=subprocess_env(),
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        proc = wospp("run", str(config), "--out", str(out), "--workers", "1", "--no-progress")
        assert_clean_exit(proc, 2)
        assert f"pid {holder.pid}" in proc.stderr and str(out) in proc.stderr
        assert not (out / "runs.parquet").exists()
        # repairing is writing too
        assert_clean_exit(wospp("check", str(out), "--repair"), 2)
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(timeout=30)
    # the holder is gone: its lock went with it
    assert_clean_exit(
        wospp("run", str(config), "--out", str(out), "--workers", "1", "--no-progress")
    )
    run_experiment(load_config(config), tmp_path / "whole", workers=1, progress=False)
    assert_same_results(out, tmp_path / "whole")


@pytest.mark.slow
def test_two_sweeps_at_once_one_runs_the_other_is_refused(tmp_path):
    config = write_small(tmp_path, seeds=6)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "wospp_des", "run", str(config), "--out", str(out)]
    procs = [
        subprocess.Popen(
            [*cmd, "--workers", "1", "--no-progress"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=subprocess_env(),
        )
        for _ in range(2)
    ]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(code for code, _ in results)
    if codes == [0, 0]:  # the first finished before the second started: it skipped all
        return
    assert codes == [0, 2], results
    assert "another wospp process" in next(err for code, err in results if code == 2)
    run_experiment(load_config(config), tmp_path / "whole", workers=1, progress=False)
    assert_same_results(out, tmp_path / "whole")


@pytest.mark.slow
def test_a_planted_symlink_at_a_temporary_name_is_not_followed(tmp_path):
    config = write_small(tmp_path)
    out = tmp_path / "out"
    run_experiment(load_config(config), out, workers=1, progress=False)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    # the names an older version would have used, for this process and its pid neighbours
    for pid in range(os.getpid() - 5, os.getpid() + 50):
        for name in ("manifest.json", "experiment.toml"):
            (out / f".tmp-{pid}-{name}").symlink_to(victim)
        for table in ("runs", "metrics"):
            (out / f"{table}.parquet" / f".tmp-{pid}-part-0-schema.parquet").symlink_to(victim)
    grown = write_small(tmp_path, "grown.toml", seeds=3)
    report = run_experiment(load_config(grown), out, workers=1, progress=False)
    assert report.done == 2
    assert victim.read_text() == "precious"
    run_experiment(load_config(grown), tmp_path / "whole", workers=1, progress=False)
    assert_same_results(out, tmp_path / "whole")


def test_temporary_files_get_unpredictable_names(tmp_path, monkeypatch):
    from wospp_des.experiment import store

    seen = []
    real = os.replace

    def spy(src, dst):
        seen.append(Path(src).name)
        real(src, dst)

    monkeypatch.setattr(store.os, "replace", spy)
    run_experiment(load_config(write_small(tmp_path)), tmp_path / "out", workers=1, progress=False)
    manifests = [n for n in seen if n.endswith("-manifest.json")]
    assert manifests and all(n.startswith(".tmp-") for n in manifests)
    assert all(f"-{os.getpid()}-" not in n for n in seen)
    assert len(set(seen)) == len(seen)


@pytest.mark.slow
@pytest.mark.parametrize("entry", ["runs.parquet", "metrics.parquet", "manifest.json"])
def test_a_symlinked_entry_is_refused(tmp_path, entry):
    config = write_small(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / entry).symlink_to(elsewhere)
    proc = wospp("run", str(config), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(proc, 2)
    assert entry in proc.stderr and "symlink" in proc.stderr
    assert list(elsewhere.iterdir()) == []


def edit_graph(tmp_path: Path) -> None:
    """Drop the edges of node 0 from the graph file beside the config."""
    graph = tmp_path / "net" / "g.edgelist"
    lines = graph.read_text().splitlines()
    graph.write_text("\n".join(line for line in lines if not line.startswith("0 ")) + "\n")


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["delete", "garble"])
def test_a_changed_topology_file_is_found_without_the_manifest(tmp_path, damage):
    out = tmp_path / "out"
    config = graph_config(tmp_path, 2)
    run_experiment(load_config(config), out, workers=1, progress=False)
    assert_clean_exit(wospp("check", str(out)))
    manifest = out / "manifest.json"
    if damage == "delete":
        manifest.unlink()
    else:
        manifest.write_text("{not json")
    edit_graph(tmp_path)
    before = sorted(os.listdir(out / "runs.parquet"))
    proc = wospp("check", str(out))
    assert_clean_exit(proc, 1)
    assert "input file net/g.edgelist changed since these results were made" in proc.stdout
    assert f"in {load_config(config).n_runs} runs part(s)" in proc.stdout
    grown = graph_config(tmp_path, 3)
    proc = wospp("run", str(grown), "--out", str(out), "--workers", "1", "--no-progress")
    assert_clean_exit(proc, 2)
    assert "input file net/g.edgelist changed" in proc.stderr and "--force" in proc.stderr
    assert sorted(os.listdir(out / "runs.parquet")) == before  # nothing was run
    # --force starts again on the new graph: the results of a fresh sweep, clean
    assert_clean_exit(
        wospp("run", str(grown), "--out", str(out), "--workers", "1", "--no-progress", "--force")
    )
    assert_same_results(out, run_fresh(grown, tmp_path / "fresh"))
    assert_clean_exit(wospp("check", str(out)))


def run_fresh(config: Path, out: Path) -> Path:
    run_experiment(load_config(config), out, workers=1, progress=False)
    return out


def test_runs_of_two_versions_of_a_graph_are_a_problem_for_check(tmp_path):
    import shutil

    first = graph_config(tmp_path, 2)
    old = run_fresh(first, tmp_path / "old")
    edit_graph(tmp_path)
    new = run_fresh(graph_config(tmp_path, 3), tmp_path / "new")
    # the third run of the new graph copied beside the two of the old one
    extra = sorted(set(os.listdir(new / "runs.parquet")) - set(os.listdir(old / "runs.parquet")))
    points = len(load_config(first).points)
    assert len(extra) == points
    for table in ("runs", "metrics"):
        for name in extra:
            shutil.copy(new / f"{table}.parquet" / name, old / f"{table}.parquet" / name)
    (old / "manifest.json").unlink()
    proc = wospp("check", str(old))
    assert_clean_exit(proc, 1)
    assert "runs made from 2 versions of input file net/g.edgelist" in proc.stdout
    assert f" in {2 * points}, " in proc.stdout or f" in {2 * points} runs" in proc.stdout
    assert f" in {points}, " in proc.stdout or f" in {points} runs" in proc.stdout


def test_parts_that_record_no_inputs_stay_readable_and_unchecked(tmp_path):
    import pyarrow.parquet as pq

    from wospp_des.experiment.parts import INPUTS_KEY

    out = tmp_path / "out"
    config = graph_config(tmp_path, 2)
    run_fresh(config, out)
    recorded = 0
    for part in (out / "runs.parquet").glob("part-*.parquet"):
        table = pq.read_table(part)
        recorded += INPUTS_KEY in (table.schema.metadata or {})
        pq.write_table(table.replace_schema_metadata(None), part)  # as older versions wrote
    assert recorded == load_config(config).n_runs
    (out / "manifest.json").unlink()
    edit_graph(tmp_path)
    # nothing records the old graph: the check and the resume cannot tell
    assert_clean_exit(wospp("check", str(out)), 1)  # the manifest is missing, nothing else
    report = run_experiment(load_config(graph_config(tmp_path, 3)), out, workers=1, progress=False)
    assert (report.done, report.skipped) == (len(load_config(config).points), recorded)
