"""Benchmark of the end of a sweep: what finishing and resuming cost as the runs grow.

Builds a sweep of ``--runs`` tiny runs (the synchronization primitive on 6 agents for
5 timer periods, one point, N seeds), runs it with ``wospp run`` in a subprocess on
``--workers`` workers, and prints

* the driver's peak memory while the runs ran (its ``VmHWM`` when the last runs part
  appeared) and over the whole command (after the last run too: the overview, the
  warnings), from the driver process alone, not its workers;
* the finishing time: from the last runs part to the end of the command;
* the time and peak memory of rerunning the finished folder (nothing to do).

``--tree`` runs another checkout of the project (for a before/after comparison on the
same machine).

Usage::

    python benchmarks/finish.py                   # 5000 runs
    python benchmarks/finish.py --runs 1000 --workers 2
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CONFIG = """\
[experiment]
name = "finish"
seeds = {runs}
horizon = "5 tp_max"

[primitive]
name = "synchronization"

[params]
tp_max = 20

[topology]
kind = "ring"
n = 6
"""


def _vm(pid: int, key: str) -> int | None:
    """``key`` (``VmHWM``, ``VmRSS``) of process ``pid`` in KiB, or None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        return None
    return None


def _parts(folder: Path) -> int:
    try:
        return sum(1 for e in os.scandir(folder) if e.name.startswith("part-")) - 1
    except OSError:
        return 0


def wospp_run(tree: Path, config: Path, out: Path, workers: int, runs: int) -> dict[str, float]:
    """Run ``wospp run`` and watch its driver; its figures (seconds, MiB)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    cmd = [sys.executable, "-m", "wospp_des", "run", str(config), "--out", str(out)]
    cmd += ["--workers", str(workers), "--no-progress"]
    errors = out.parent / "stderr.txt"
    t0 = time.perf_counter()
    with errors.open("wb") as err:
        # run from the scratch folder: ``-m`` would find the package of the working directory
        proc = subprocess.Popen(cmd, env=env, cwd=out.parent, stdout=subprocess.DEVNULL, stderr=err)
    running_peak = last_part = None
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)  # its own rusage, when it ends
        if pid:
            break
        if last_part is None and _parts(out / "runs.parquet") >= runs:
            last_part = time.perf_counter()
            running_peak = _vm(proc.pid, "VmHWM")
        time.sleep(0.05)
    end = time.perf_counter()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"wospp run failed: {errors.read_text()}")
    return {
        "wall_s": end - t0,
        "finish_s": end - last_part if last_part is not None else float("nan"),
        "running_peak_mib": running_peak / 1024 if running_peak else float("nan"),
        "peak_mib": usage.ru_maxrss / 1024,
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tree", type=Path, default=ROOT, help="checkout to run")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="wospp-finish-") as tmp:
        config = Path(tmp) / "finish.toml"
        config.write_text(CONFIG.format(runs=args.runs), encoding="utf-8")
        out = Path(tmp) / "out"
        print(f"{args.runs} tiny runs on {args.workers} workers ({args.tree})", flush=True)
        first = wospp_run(args.tree, config, out, args.workers, args.runs)
        print(
            f"sweep: {first['wall_s']:.1f} s; driver peak {first['running_peak_mib']:.0f} MiB "
            f"while running, {first['peak_mib']:.0f} MiB in all; finishing after the last "
            f"run {first['finish_s']:.1f} s",
            flush=True,
        )
        again = wospp_run(args.tree, config, out, args.workers, 0)
        print(
            f"resume with nothing to do: {again['wall_s']:.1f} s, driver peak "
            f"{again['peak_mib']:.0f} MiB"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
