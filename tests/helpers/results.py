"""Helpers of the results-directory tests: a small sweep, table comparisons, subprocesses.

Imported by the tests of ``tests/experiment/`` as ``helpers.results``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
TESTS = ROOT / "tests"

SMALL = """\
[experiment]
name = "small"
seeds = {seeds}
horizon = "5 tp_max"
sample_every = 5
{engine}
[primitive]
name = "synchronization"

[params]
t_ref = 4
tp_max = 20

[topology]
{topology}

[sweep]
"channel.p_loss" = {losses}

[output]
traces = {traces}
"""

DISC = 'kind = "random_disc"\nn = 8\nradius = 1.2'


def small_text(
    *,
    seeds: int = 2,
    traces: bool = False,
    topology: str = DISC,
    losses: str = "[0.0, 0.3]",
    engine: str | None = None,
) -> str:
    """A sweep of the synchronization primitive over ``losses`` on a tiny graph.

    ``engine`` sets ``experiment.engine`` (left out: the config default, ``"auto"``,
    which runs a sweep of tiny swarms as batches on the vector engine).
    """
    line = f'engine = "{engine}"\n' if engine is not None else ""
    return SMALL.format(
        seeds=seeds, traces=str(traces).lower(), topology=topology, losses=losses, engine=line
    )


def write_small(folder: Path, name: str = "small.toml", **kwargs) -> Path:
    """Write a small config into ``folder`` (keywords as :func:`small_text`); its path."""
    path = folder / name
    path.write_text(small_text(**kwargs), encoding="utf-8")
    return path


def read(out: Path, table: str) -> pd.DataFrame:
    """A results table sorted, without the wall-clock columns."""
    df = pd.read_parquet(out / f"{table}.parquet")
    df = df.drop(columns=[c for c in ("wall_s", "sim_wall_s") if c in df.columns])
    keys = [c for c in ("run_id", "time", "metric", "agent", "event") if c in df.columns]
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def assert_same_results(a: Path, b: Path, tables=("runs", "metrics")) -> None:
    """The tables of two results directories are equal (apart from wall times)."""
    for table in tables:
        pd.testing.assert_frame_equal(read(a, table), read(b, table))


def wospp(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``wospp ARGS`` in a subprocess with this tree (and the test helpers) importable."""
    return subprocess.run(
        [sys.executable, "-m", "wospp_des", *args],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        timeout=timeout,
    )


def subprocess_env() -> dict[str, str]:
    """The environment for a ``wospp`` subprocess (this tree and ``helpers`` importable)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS), env.get("PYTHONPATH", "")])
    return env
