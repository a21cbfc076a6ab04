"""Soak: a 2,000-run sweep under random SIGKILLs of its driver and its pool workers.

The sweep runs as ``wospp run --workers 2`` in a subprocess. A seeded schedule waits
for a random number of further finished runs, then kills either the driver (which is
started again, resuming the folder) or one of its pool workers (the driver replaces the
pool and retries the runs that were in flight). Runs whose worker died twice are
recorded failed; the restarts pass ``--retry-failed`` so those are redone. Once a
sweep finishes, its ``runs`` and ``metrics`` must equal those of the same
sweep done undisturbed in this process (apart from wall times), with no duplicate, no
part moved aside and no temporary file left.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wospp_des.experiment.parts import SCHEMA_PART, TMP_PREFIX
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config

from helpers.mortal import pool_workers
from helpers.results import assert_same_results, read, subprocess_env, write_small

RUNS = 2_000
DRIVER_KILLS = 3
WORKER_KILLS = 5
TINY = 'kind = "random_disc"\nn = 5\nradius = 1.2'


def _finished(out: Path) -> int:
    try:
        names = os.listdir(out / "runs.parquet")
    except FileNotFoundError:
        return 0
    return sum(1 for n in names if not n.startswith(".") and n != SCHEMA_PART)


def _start(config: Path, out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "wospp_des", "run", str(config), "--out", str(out)]
    return subprocess.Popen(
        [*cmd, "--workers", "2", "--no-progress", "--retry-failed"],
        env=subprocess_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.slow
def test_a_sweep_killed_again_and_again_ends_equal_to_an_undisturbed_one(tmp_path):
    # run by run, so that workers have runs to die in (under "auto" they come in batches)
    config = write_small(tmp_path, seeds=RUNS // 2, topology=TINY, engine="simpy")
    out = tmp_path / "soak"
    rng = random.Random(20261216)
    schedule = ["driver"] * DRIVER_KILLS + ["worker"] * WORKER_KILLS
    rng.shuffle(schedule)
    kills = {"driver": 0, "worker": 0}
    deadline = time.monotonic() + 240
    proc = _start(config, out)
    try:
        while True:
            assert time.monotonic() < deadline, f"no end in sight: {_finished(out)} runs"
            target = schedule.pop() if schedule else None
            # kills come early, so that a restarted driver checks few finished parts
            wait_for = _finished(out) + rng.randrange(30, 150)
            while proc.poll() is None and target is not None and _finished(out) < wait_for:
                time.sleep(0.01)
            if proc.poll() is not None:  # finished (0), or some runs failed (1): go again
                stderr = proc.stderr.read() if proc.stderr else ""
                assert proc.returncode in (0, 1), stderr
                assert "Traceback" not in stderr, stderr
                if proc.returncode == 0 and _finished(out) == RUNS:
                    break
                proc = _start(config, out)
                continue
            if target == "worker":
                workers = pool_workers(proc.pid)
                if workers:
                    os.kill(rng.choice(workers), signal.SIGKILL)
                    kills["worker"] += 1
            elif target == "driver":
                proc.kill()
                proc.wait()
                kills["driver"] += 1
                proc = _start(config, out)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert kills["driver"] == DRIVER_KILLS and kills["worker"] >= WORKER_KILLS // 2, kills
    whole = tmp_path / "whole"
    run_experiment(load_config(config), whole, workers=1, progress=False)
    assert_same_results(out, whole, tables=("runs", "metrics"))
    runs = read(out, "runs")
    assert len(runs) == RUNS and runs["run_id"].is_unique and set(runs["status"]) == {"ok"}
    assert not (out / "corrupt").exists()
    assert not list(out.rglob(f"{TMP_PREFIX}*")), "temporary files were left"
