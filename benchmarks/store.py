"""The cost of checking a results directory: a resumed sweep's scan and part-by-part reads.

Builds a 1,500-run directory (one small synchronization run stored under 1,500 run ids,
runs and metrics parts) and times, best of three:

* ``pandas.read_parquet`` of each dataset folder (how readers load a sound folder),
* reading the folder part by part (what :func:`wospp_des.analysis.load.load_results`
  falls back to when one part is bad), and
* :func:`wospp_des.experiment.store.scan_table` (what a resumed sweep and ``wospp
  check`` do: every runs and metrics part read whole).

Usage::

    python benchmarks/store.py [--runs 1500]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pandas as pd

from wospp_des.analysis.load import _read_parts
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.store import PartTable, frame_table, row_table, scan_table
from wospp_des.experiment.validate import load_config

CONFIG = """\
[experiment]
name = "parts"
horizon = "10 tp_max"
sample_every = 5

[primitive]
name = "synchronization"

[params]
t_ref = 4
tp_max = 20

[topology]
kind = "random_disc"
n = 20
radius = 1.0
"""


def best(func, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1500)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "parts.toml"
        config.write_text(CONFIG, encoding="utf-8")
        one = Path(tmp) / "one"
        run_experiment(load_config(config), one, workers=1, progress=False)
        row = pd.read_parquet(one / "runs.parquet").iloc[0].to_dict()
        metrics = pd.read_parquet(one / "metrics.parquet")
        out = Path(tmp) / "many"
        runs_t = PartTable(out / "runs.parquet", {})
        metrics_t = PartTable(out / "metrics.parquet", {})
        for k in range(args.runs):
            rid = f"{k:016x}"
            metrics_t.write(rid, frame_table(metrics.assign(run_id=rid)))
            runs_t.write(rid, row_table({**row, "run_id": rid}))
        print(f"{args.runs} runs, {len(metrics)} metric rows per run")
        for table in ("runs", "metrics"):
            folder = out / f"{table}.parquet"
            whole = best(lambda folder=folder: pd.read_parquet(folder))
            parts = best(lambda folder=folder: _read_parts(folder))
            scan = best(lambda folder=folder, table=table: scan_table(folder, table))
            print(
                f"  {table:8s} read_parquet {whole:6.2f} s   part by part {parts:6.2f} s "
                f"({parts / whole:4.1f}x)   scan {scan:6.2f} s ({scan / whole:4.1f}x)"
            )


if __name__ == "__main__":
    main()
