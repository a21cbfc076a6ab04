"""Pool workers that die (SIGKILL) do not stop or hang a sweep; the driver's memory stays flat."""

from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from wospp_des.experiment.batches import group_runs
from wospp_des.experiment.runner import run_experiment, run_one
from wospp_des.experiment.validate import load_config

from helpers.mortal import pool_workers
from helpers.results import assert_same_results, read, subprocess_env, write_small

MORTAL = """\
[experiment]
name = "mortal"
seeds = 3
horizon = 60
allow_import = true
engine = "{engine}"

[primitive]
name = "helpers.mortal:{primitive}"

[params]
tp_max = 10
once = "{once}"

[topology]
kind = "random_disc"
n = 6
radius = 1.0

[sweep]
"params.die" = [false, true]
"""


def mortal_config(tmp_path: Path, once: str, engine: str = "simpy") -> Path:
    path = tmp_path / "mortal.toml"
    # on the vector engine, a primitive whose runs batch (its groups are one task each)
    primitive = "Mortal" if engine == "simpy" else "MortalBatch"
    path.write_text(MORTAL.format(once=once, engine=engine, primitive=primitive), encoding="utf-8")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_a_run_whose_worker_dies_once_is_retried_and_the_sweep_goes_on(tmp_path, engine):
    marker = tmp_path / "died-once"
    exp = load_config(mortal_config(tmp_path, str(marker), engine))
    # on the vector engine the three runs of each point are one task: the death of one
    # breaks a group of three, whose runs are retried alone and all live
    sizes = [len(g) for g in group_runs(list(exp.runs()), 2)]
    assert sizes == ([1] * 6 if engine == "simpy" else [3, 3])
    report = run_experiment(exp, tmp_path / "out", workers=2, progress=False)
    assert marker.exists(), "no worker was killed"
    assert (report.done, report.failed) == (6, 0)
    # undisturbed: the marker exists, so no run dies (and one worker runs in-process)
    run_experiment(exp, tmp_path / "whole", workers=1, progress=False)
    assert_same_results(tmp_path / "out", tmp_path / "whole")


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_a_run_whose_worker_dies_twice_is_recorded_failed_with_the_cause(tmp_path, engine):
    config = mortal_config(tmp_path, "", engine)  # vector: a group dies, then each run alone
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "wospp_des", "run", str(config), "--out", str(out)]
    proc = subprocess.run(
        [*cmd, "--workers", "2", "--no-progress"],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "3 of 6 run(s) failed" in proc.stderr, proc.stderr
    runs = read(out, "runs")
    failed = runs[runs["status"] == "failed"]
    assert failed["params.die"].all() and len(failed) == 3
    assert (failed["error"] == "worker process died: signal 9").all()
    # the runs that did not die are the runs an undisturbed worker gives
    exp = load_config(config)
    for spec in exp.runs():
        if spec.point["params.die"]:
            continue
        alone = run_one(spec)
        row = runs[runs["run_id"] == spec.run_id].iloc[0]
        for key, value in alone.row.items():
            if key not in ("wall_s", "sim_wall_s"):
                assert row[key] == value or (pd.isna(row[key]) and value is None), key
        metrics = read(out, "metrics")
        mine = metrics[metrics["run_id"] == spec.run_id].reset_index(drop=True)
        expected = alone.metrics.sort_values(["time", "metric"]).reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, expected, check_dtype=False)
    # a rerun with --retry-failed tries them again (and they die again)
    again = subprocess.run(
        [*cmd, "--workers", "2", "--no-progress", "--retry-failed"],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        timeout=300,
    )
    assert again.returncode == 1 and "3 done now, 3 already there" in again.stdout


@pytest.mark.slow
def test_killing_a_pool_worker_from_outside_neither_hangs_nor_loses_runs(tmp_path):
    config = write_small(tmp_path, seeds=8, traces=True)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            *(
                "wospp_des",
                "run",
                str(config),
                "--out",
                str(out),
                "--workers",
                "2",
                "--no-progress",
            ),
        ],
        env=subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    killed = None
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            parts = list((out / "runs.parquet").glob("part-*.parquet"))
            workers = pool_workers(proc.pid)
            if len(parts) >= 3 and workers:
                killed = workers[0]
                os.kill(killed, signal.SIGKILL)
                break
            time.sleep(0.01)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert killed is not None, "the sweep finished before a worker could be killed"
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr and "16 done now" in stdout
    run_experiment(load_config(config), tmp_path / "whole", workers=1, progress=False)
    assert_same_results(out, tmp_path / "whole", tables=("runs", "metrics", "traces"))


@pytest.mark.slow
def test_in_process_runs_leave_no_simulation_behind(tmp_path, monkeypatch):
    import wospp_des.experiment.executors as executors
    from wospp_des.engine.simulation import Simulation

    def simulations() -> int:
        # type(), not isinstance(): a dead weak proxy (numba keeps some) raises on __class__
        return sum(issubclass(type(o), Simulation) for o in gc.get_objects())

    alive = []
    # the SimPy engine, run by run (under "auto" a sweep of tiny swarms is one batch)
    exp = load_config(write_small(tmp_path, seeds=10, engine="simpy"))
    gc.collect()
    # every collection is affordable: the finished runs' simulations never pile up
    monkeypatch.setattr(executors, "GC_SHARE", 1e9)
    run_experiment(
        exp,
        tmp_path / "a",
        workers=1,
        progress=False,
        on_output=lambda _: alive.append(simulations()),
    )
    assert max(alive) <= 1, alive
    # none is collectable: they are collected at the end of the sweep at the latest
    monkeypatch.setattr(executors, "GC_SHARE", 1e-9)
    run_experiment(exp, tmp_path / "b", workers=1, progress=False)
    assert simulations() == 0


@pytest.mark.slow
def test_parts_staged_by_pool_workers_equal_the_in_process_ones(tmp_path):
    exp = load_config(write_small(tmp_path, seeds=2, traces=True))
    run_experiment(exp, tmp_path / "w1", workers=1, progress=False)
    run_experiment(exp, tmp_path / "w2", workers=2, progress=False)
    assert_same_results(tmp_path / "w1", tmp_path / "w2", tables=("runs", "metrics", "traces"))
    for table in ("metrics", "traces"):
        staged = sorted((tmp_path / "w2" / f"{table}.parquet").iterdir())
        assert not [p for p in staged if p.name.startswith(".")], "a staged file was left"
        pd.testing.assert_frame_equal(
            pd.read_parquet(staged[1]),
            pd.read_parquet(tmp_path / "w1" / f"{table}.parquet" / staged[1].name),
        )
