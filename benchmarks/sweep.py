"""Benchmark of the experiment runner: the figure 9 grid on 1 and 2 workers.

Runs the figure 9 sweep (``experiments/fig09_size_estimation.toml``: N = 10..100 x
tp_max = 100..1500, 150 points) with 3 seeds = 450 runs, once per worker count, each in
a fresh process into a fresh results directory, and prints runs per second, total wall
time, the scaling ratio and the driver's peak memory (``ru_maxrss`` of the driver
process, and the peak of Python allocations traced by :mod:`tracemalloc` while the
sweep ran, with two or more workers; with one worker the runs execute in the driver, so
its RSS includes them and tracing, which would slow them down, is off).
It also checks that both worker counts wrote identical tables.

With ``--engines simpy vector`` (or ``auto``) it runs the grid once per engine instead (on the first
of ``--workers``, each in a fresh process), prints both wall times and their ratio and
checks that both engines wrote the same tables. ``--seeds``, ``--n`` and ``--tp-max``
select a subset of the grid (seeds 0..K-1; the listed values of each swept key), for
when the SimPy engine's full grid takes too long.

Usage::

    python benchmarks/sweep.py                       # full horizon, 25 tp_max
    python benchmarks/sweep.py --horizon "5 tp_max"  # a fifth of the work
    python benchmarks/sweep.py --engines simpy vector --workers 2 --seeds 10
    python benchmarks/sweep.py --engines simpy vector --workers 2 --seeds 2 --n 10 50 100
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "experiments" / "fig09_size_estimation.toml"
FULL_HORIZON = "25 tp_max"


def scaled_config(
    seeds: int,
    horizon: str,
    engine: str | None = None,
    ns: list[int] | None = None,
    tp_maxes: list[int] | None = None,
) -> str:
    """The figure 9 config text with ``seeds``, ``horizon`` (and the engine and the
    swept values, if given) replaced."""
    text = CONFIG.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^seeds = .*$", f"seeds = {seeds}", text)
    text = re.sub(r"(?m)^horizon = .*$", f'horizon = "{horizon}"', text)
    if engine is not None:
        text = re.sub(r"(?m)^(horizon = .*)$", rf'\1\nengine = "{engine}"', text, count=1)
    if ns is not None:
        text = re.sub(r'(?m)^"topology.n" = .*$', f'"topology.n" = {ns}', text)
    if tp_maxes is not None:
        text = re.sub(r'(?ms)^"params.tp_max" = \[.*?\]', f'"params.tp_max" = {tp_maxes}', text)
    return text


def measure(config: Path, out: Path, workers: int) -> dict:
    """Run the sweep in this process and return its figures (a child process's job)."""
    from wospp_des.experiment.runner import run_experiment
    from wospp_des.experiment.validate import load_config

    experiment = load_config(config)
    # With one worker the runs execute here, and tracing would slow them several times.
    traced = workers > 1
    if traced:
        tracemalloc.start()
    t0 = time.perf_counter()
    report = run_experiment(experiment, out, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] if traced else None
    tracemalloc.stop()
    self_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {
        "workers": workers,
        "runs": report.done,
        "failed": report.failed,
        "wall_s": wall,
        "runs_per_s": report.done / wall if wall > 0 else float("nan"),
        "driver_maxrss_mib": self_kib / 1024,
        "worker_maxrss_mib": child_kib / 1024,
        "driver_traced_peak_mib": peak / 2**20 if peak is not None else None,
    }


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i
    return total


def parallel_capacity(workers: int, n: int = 5_000_000) -> float:
    """Speed-up of ``workers`` CPU-bound processes over the same work done serially.

    A control for the scaling figure: on a machine shared with other work it is well
    below ``workers``, and the sweep cannot scale better than this.
    """
    import multiprocessing

    t0 = time.perf_counter()
    for _ in range(workers):
        _burn(n)
    serial = time.perf_counter() - t0
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        pool.map(_burn, [1] * workers)  # start the processes first
        t0 = time.perf_counter()
        pool.map(_burn, [n] * workers)
        parallel = time.perf_counter() - t0
    return serial / parallel


def same_tables(a: Path, b: Path) -> bool:
    """True if both results directories hold the same runs and metrics (wall times aside)."""
    import pandas as pd

    for table, keys in (("runs", ["run_id"]), ("metrics", ["run_id", "time", "metric"])):
        x, y = (
            pd.read_parquet(d / f"{table}.parquet")
            .drop(columns=["wall_s", "sim_wall_s", "experiment.engine", "engine"], errors="ignore")
            .sort_values(keys, kind="stable")
            .reset_index(drop=True)
            for d in (a, b)
        )
        if not x.equals(y):
            return False
    return True


def _child(config: Path, out: Path, workers: int) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.run(
        [sys.executable, __file__, "--child", str(config), str(out), str(workers)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def compare_engines(args: argparse.Namespace) -> int:
    """The grid (or the chosen subset) once per engine; wall times, ratio, same tables."""
    workers = args.workers[0]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        points = len(args.n or range(10)) * len(args.tp_max or range(15))
        print(
            f"figure 9 grid: {points} points x {args.seeds} seeds = {points * args.seeds} "
            f"runs, horizon {args.horizon}, {workers} workers"
        )
        print(f"  machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
        walls = {}
        for engine in args.engines:
            config = tmp / f"fig09_{engine}.toml"
            text = scaled_config(args.seeds, args.horizon, engine, args.n, args.tp_max)
            config.write_text(text, encoding="utf-8")
            r = _child(config, tmp / f"out-{engine}", workers)
            walls[engine] = r["wall_s"]
            print(
                f"engine={engine}: {r['runs']} runs ({r['failed']} failed) in "
                f"{r['wall_s']:.1f} s = {r['runs_per_s']:.2f} runs/s",
                flush=True,
            )
        for other in ("vector", "auto"):
            if "simpy" in walls and other in walls:
                print(f"{other} engine {walls['simpy'] / walls[other]:.2f}x the SimPy engine")
                a, b = tmp / "out-simpy", tmp / f"out-{other}"
                print(f"identical tables, simpy and {other}: {same_tables(a, b)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--horizon", default=FULL_HORIZON, help='e.g. "5 tp_max"')
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--engines", nargs="+", choices=["simpy", "vector", "auto"])
    parser.add_argument("--n", type=int, nargs="+", help="swept N values (a subset)")
    parser.add_argument("--tp-max", type=int, nargs="+", help="swept tp_max values (a subset)")
    parser.add_argument(
        "--child", nargs=3, metavar=("CONFIG", "OUT", "WORKERS"), help=argparse.SUPPRESS
    )
    args = parser.parse_args(argv)
    if args.child:
        config, out, workers = args.child
        print(json.dumps(measure(Path(config), Path(out), int(workers))))
        return 0

    if args.engines:
        return compare_engines(args)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        config = tmp / "fig09_bench.toml"
        config.write_text(scaled_config(args.seeds, args.horizon), encoding="utf-8")
        print(f"figure 9 grid: 150 points x {args.seeds} seeds, horizon {args.horizon}")
        if args.horizon != FULL_HORIZON:
            print(f"  (scaled down from the figure's {FULL_HORIZON}; runs are shorter)")
        print(f"  machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
        for workers in args.workers[1:]:
            print(
                f"  control: {workers} CPU-bound processes run "
                f"{parallel_capacity(workers):.2f}x faster than serially"
            )
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
        results = []
        for workers in args.workers:
            out = tmp / f"out-{workers}"
            proc = subprocess.run(
                [sys.executable, __file__, "--child", str(config), str(out), str(workers)],
                capture_output=True,
                text=True,
                env=env,
                check=True,
            )
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            results.append(r)
            traced = r["driver_traced_peak_mib"]
            traced_text = (
                f"traced Python peak {traced:.1f} MiB"
                if traced is not None
                else "runs in the driver, not traced"
            )
            print(
                f"workers={r['workers']}: {r['runs']} runs ({r['failed']} failed) in "
                f"{r['wall_s']:.1f} s = {r['runs_per_s']:.2f} runs/s; driver peak RSS "
                f"{r['driver_maxrss_mib']:.0f} MiB ({traced_text}); largest worker RSS "
                f"{r['worker_maxrss_mib']:.0f} MiB"
            )
        base = results[0]
        for r in results[1:]:
            ratio = base["wall_s"] / r["wall_s"]
            print(
                f"scaling {base['workers']} -> {r['workers']} workers: {ratio:.2f}x "
                f"(efficiency {ratio / (r['workers'] / base['workers']):.0%})"
            )
        if len(results) > 1:
            a, b = (tmp / f"out-{r['workers']}" for r in results[:2])
            print(f"identical tables across worker counts: {same_tables(a, b)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
