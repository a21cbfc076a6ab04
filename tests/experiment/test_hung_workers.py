"""Pool workers that stop (SIGSTOP) or runs that never end do not hang a sweep."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from wospp_des.errors import ConfigError
from wospp_des.experiment.runner import run_experiment, run_one
from wospp_des.experiment.validate import load_config

from helpers.mortal import pool_workers
from helpers.results import assert_same_results, read, subprocess_env, wospp

STALLING = """\
[experiment]
name = "stalling"
seeds = {seeds}
horizon = 60
allow_import = true
engine = "{engine}"
{limit}

[primitive]
name = "helpers.mortal:{primitive}"

[params]
tp_max = 10
once = "{once}"
how = "{how}"

[topology]
kind = "random_disc"
n = 6
radius = 1.0

[sweep]
"params.die" = [false, true]
"""


def stalling_config(
    tmp_path: Path,
    how: str,
    once: str = "",
    *,
    engine: str = "simpy",
    seeds: int = 2,
    run_timeout: float | None = None,
) -> Path:
    path = tmp_path / "stalling.toml"
    limit = "" if run_timeout is None else f"run_timeout = {run_timeout}"
    primitive = "Mortal" if engine == "simpy" else "MortalBatch"
    text = STALLING.format(
        seeds=seeds, engine=engine, limit=limit, primitive=primitive, once=once, how=how
    )
    path.write_text(text, encoding="utf-8")
    return path


def wospp_run(config: Path, out: Path, *args: str, timeout: float = 240) -> tuple[int, str, str]:
    """``wospp run`` in a subprocess; on a hang, its workers (stopped ones too) are killed."""
    cmd = [sys.executable, "-m", "wospp_des", "run", str(config), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--no-progress", *args],
        env=subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        for pid in pool_workers(proc.pid):
            os.kill(pid, signal.SIGKILL)
        proc.kill()
        proc.communicate()
        pytest.fail(f"the sweep hung for {timeout} s")
    return proc.returncode, stdout, stderr


@pytest.mark.slow
def test_a_worker_stopped_once_is_killed_and_its_run_retried(tmp_path):
    marker = tmp_path / "stopped-once"
    config = stalling_config(tmp_path, "stop", str(marker))
    code, stdout, stderr = wospp_run(
        config, tmp_path / "out", "--workers", "2", "--worker-timeout", "3"
    )
    assert marker.exists(), "no worker stopped"
    assert code == 0, stderr
    assert "4 done now" in stdout and "0 failed" in stdout, stdout
    assert wospp("check", str(tmp_path / "out")).returncode == 0  # nothing left behind
    # undisturbed (the marker exists, so nothing stops): the same tables
    run_experiment(load_config(config), tmp_path / "whole", workers=1, progress=False)
    assert_same_results(tmp_path / "out", tmp_path / "whole")


@pytest.mark.slow
def test_a_run_whose_worker_stops_every_time_is_recorded_failed(tmp_path):
    config = stalling_config(tmp_path, "stop", seeds=1)
    code, _, stderr = wospp_run(config, tmp_path / "out", "--workers", "2", "--worker-timeout", "2")
    assert code == 1 and "1 of 2 run(s) failed" in stderr, stderr
    runs = read(tmp_path / "out", "runs")
    failed = runs[runs["params.die"]].iloc[0]
    assert failed["status"] == "failed"
    assert failed["error"].startswith("worker process stopped responding for "), failed["error"]
    assert (runs.loc[~runs["params.die"], "status"] == "ok").all()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("engine", "workers", "limit"),
    [("simpy", 1, 1), ("simpy", 2, 1), pytest.param("vector", 2, 4, marks=pytest.mark.slow)],
)
def test_a_run_past_its_run_timeout_is_recorded_timeout_and_the_others_complete(
    tmp_path, engine, workers, limit
):
    # on the vector engine a point's two runs are one task (limit 2 x 4 s: the first
    # batch compiles), whose runs are retried alone when it overruns
    config = stalling_config(tmp_path, "hang", engine=engine, run_timeout=limit)
    exp = load_config(config)
    report = run_experiment(exp, tmp_path / "out", workers=workers, progress=False)
    n = exp.n_runs // 2
    assert (report.done, report.failed) == (2 * n, n)
    runs = read(tmp_path / "out", "runs")
    stopped = runs[runs["params.die"]]
    assert (stopped["status"] == "timeout").all(), stopped[["status", "error"]]
    assert stopped["error"].str.contains(f"experiment.run_timeout = {limit} s").all()
    wall = pd.read_parquet(tmp_path / "out" / "runs.parquet").set_index("run_id")["wall_s"]
    assert (wall[stopped["run_id"]] >= limit).all() and (wall[stopped["run_id"]] < 60).all()
    # the others are the runs an undisturbed worker gives
    done = runs[~runs["params.die"]].set_index("run_id")
    for spec in exp.runs():
        if not spec.point["params.die"]:
            alone = run_one(spec)
            for key, value in alone.row.items():
                if key not in ("wall_s", "sim_wall_s", "run_id"):
                    got = done.loc[spec.run_id, key]
                    assert got == value or (value is None and pd.isna(got)), key
    # a timed-out run is done: a rerun redoes nothing, --retry-failed redoes it
    again = run_experiment(exp, tmp_path / "out", workers=workers, progress=False)
    assert (again.skipped, again.done) == (2 * n, 0)


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "true", '"1"'])
def test_a_bad_run_timeout_is_refused_naming_the_field(tmp_path, value):
    config = stalling_config(tmp_path, "hang")
    text = config.read_text().replace(
        "allow_import = true", f"allow_import = true\nrun_timeout = {value}"
    )
    config.write_text(text)
    with pytest.raises(
        ConfigError, match=r"experiment.run_timeout.*must be a number of seconds > 0"
    ):
        load_config(config)


def test_run_timeout_leaves_the_config_hash_alone(tmp_path):
    plain = load_config(stalling_config(tmp_path, "hang"))
    limited = load_config(stalling_config(tmp_path, "hang", run_timeout=5))
    assert plain.config_hash == limited.config_hash
    assert [s.run_id for s in plain.runs()] == [s.run_id for s in limited.runs()]


@pytest.mark.parametrize("value", [0, 0.5, -3, float("nan"), float("inf"), True])
def test_a_bad_worker_timeout_is_refused(tmp_path, value):
    exp = load_config(stalling_config(tmp_path, "hang"))
    with pytest.raises(ConfigError, match="--worker-timeout must be a number of seconds >= 1"):
        run_experiment(exp, tmp_path / "out", worker_timeout=value, progress=False)


@pytest.mark.slow
def test_a_dask_run_past_its_run_timeout_is_recorded_timeout(tmp_path):
    pytest.importorskip("distributed")
    # a Python loop that never ends: stopped inside the task, between two bytecodes
    exp = load_config(stalling_config(tmp_path, "spin", seeds=1, run_timeout=2))
    report = run_experiment(exp, tmp_path / "out", workers=2, executor="dask", progress=False)
    assert (report.done, report.failed) == (2, 1)
    runs = read(tmp_path / "out", "runs").set_index("params.die")
    assert runs.loc[True, "status"] == "timeout" and runs.loc[False, "status"] == "ok"
    assert "experiment.run_timeout = 2 s" in runs.loc[True, "error"]


def test_the_watchdog_names_silent_workers_and_overrunning_tasks():
    import multiprocessing

    from wospp_des.experiment.watchdog import Heartbeats

    beats = Heartbeats(4, multiprocessing.get_context("spawn"))
    beats.taken.value = 4
    now = 1000.0
    # slot: pid, last beat, task, task start
    for slot, (pid, beat, task, started) in enumerate(
        [
            (11, now - 0.5, 0, 0.0),
            (12, now - 9.0, 3, now - 1.0),
            (13, now - 0.2, 4, now - 6.0),
            (14, now - 0.2, 5, now - 6.0),
        ]
    ):
        beats.pids[slot], beats.beats[slot] = pid, beat
        beats.tasks[slot], beats.started[slot] = task, started
    found = beats.overdue(5.0, {4: 5.5, 5: 60.0}, now=now)
    assert [(k.pid, k.task, k.reason) for k in found] == [(12, 3, "silent"), (13, 4, "timeout")]
    assert found[0].seconds == pytest.approx(9.0) and found[1].seconds == pytest.approx(6.0)
    assert beats.overdue(10.0, {}, now=now) == []


@pytest.mark.parametrize("value", ["0", "-5", "nan"])
def test_wospp_run_refuses_a_bad_worker_timeout(tmp_path, value):
    config = stalling_config(tmp_path, "hang")
    proc = wospp("run", str(config), "--out", str(tmp_path / "out"), "--worker-timeout", value)
    assert (
        proc.returncode == 2 and "--worker-timeout must be a number of seconds >= 1" in proc.stderr
    )
    assert not (tmp_path / "out").exists()
