"""Memory of a sweep: driver and worker RSS against the number of runs and the trace length.

Three tables, each case in a fresh process (``spawn``) so that its figures are its own:

``runs``
    An in-process sweep (``--workers 1``) of a tiny config for 50, 200 and 500 runs: the
    driver's resident set size (``VmRSS``) after the sweep minus before it, with the
    garbage collections between runs (``after``, the runner as it is) and without them
    (``before``: ``gc.collect`` of the in-process executor replaced by a no-op), and the
    ratio of the sweep's CPU time with and without, to show what the collections cost
    (CPU time, not wall time, so that other work on the machine does not blur it).
``workers``
    The same sweep on a pool of two workers: the driver's RSS growth and the peak RSS of
    the largest worker (``RUSAGE_CHILDREN``), against the number of runs.
``traces``
    One run with ``traces = true`` whose trace has 10⁴, 10⁵ and 10⁶ events: the peak
    RSS of the process above its RSS before the run, with the trace kept in memory and
    written as one table at the end (``kept``, how runs stored traces before) and
    streamed to its part in chunks while the run goes (``streamed``, the runner as it
    is), and their ratio. Both are measured in the same invocation, on the same run.

Usage::

    python benchmarks/memory.py                 # all three tables
    python benchmarks/memory.py --quick         # fewer runs, traces up to 10⁵ events
    python benchmarks/memory.py --only traces   # one table (runs, workers or traces)
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

CONFIG = """\
[experiment]
name = "tiny"
seeds = {seeds}
horizon = "3 tp_max"

[primitive]
name = "synchronization"

[params]
t_ref = 4
tp_max = 10

[topology]
kind = "random_disc"
n = 6
radius = 1.2
"""

TRACED = """\
[experiment]
name = "traced"
seeds = 1
horizon = "{tp} tp_max"
sample_every = 100

[primitive]
name = "synchronization"

[params]
t_ref = 5
tp_max = 100

[topology]
kind = "random_disc"
n = 200
radius = 4.0

[output]
traces = true
"""


def rss_kb() -> int:
    """Resident set size of this process in KiB (Linux ``/proc/self/status``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def peak_kb(who: int = resource.RUSAGE_SELF) -> int:
    """Peak resident set size in KiB (``ru_maxrss``) of this process or its children."""
    return resource.getrusage(who).ru_maxrss


def _warm(tmp: str, workers: int) -> None:
    """A small sweep first, so that imports and caches are not counted."""
    import wospp_des.experiment.runner as runner
    from wospp_des.experiment.validate import load_config

    warm = Path(tmp) / "warm.toml"
    warm.write_text(CONFIG.format(seeds=5).replace('"tiny"', '"warm"'), encoding="utf-8")
    runner.run_experiment(load_config(warm), Path(tmp) / "w", workers=workers, progress=False)


def sweep_case(runs: int, collect: bool, workers: int, queue: Any) -> None:
    """Child process: a sweep of ``runs`` tiny runs; puts (RSS growth, CPU s, worker peak)."""
    import wospp_des.experiment.executors as executors
    import wospp_des.experiment.runner as runner
    from wospp_des.experiment.validate import load_config

    if not collect:
        executors.gc = type("NoGC", (), {"collect": staticmethod(lambda: 0)})
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "tiny.toml"
        config.write_text(CONFIG.format(seeds=runs), encoding="utf-8")
        exp = load_config(config)
        _warm(tmp, 1)
        start = rss_kb()
        t0 = time.process_time()
        runner.run_experiment(exp, Path(tmp) / "out", workers=workers, progress=False)
        queue.put((rss_kb() - start, time.process_time() - t0, peak_kb(resource.RUSAGE_CHILDREN)))


def trace_case(tp: int, streamed: bool, queue: Any) -> None:
    """Child process: one traced run of ``tp`` tp_max; puts (peak growth KiB, rows, wall s)."""
    import pyarrow.parquet as pq

    from wospp_des.experiment.one_run import run_one
    from wospp_des.experiment.parts import frame_table, stage_part
    from wospp_des.experiment.validate import parse_config

    warm = next(parse_config(TRACED.format(tp=2)).runs())
    with tempfile.TemporaryDirectory() as tmp:
        run_one(warm, tmp) if streamed else run_one(warm)  # imports, caches, the writer
        spec = next(parse_config(TRACED.format(tp=tp)).runs())
        start = rss_kb()
        t0 = time.perf_counter()
        if streamed:
            out = run_one(spec, tmp)
            assert isinstance(out.trace, str)
            rows = pq.ParquetFile(out.trace).metadata.num_rows
        else:
            out = run_one(spec)
            assert out.trace is not None and not isinstance(out.trace, str)
            rows = len(out.trace)
            stage_part(tmp, spec.run_id, frame_table(out.trace))
        queue.put((peak_kb() - start, rows, time.perf_counter() - t0))


def measure(target: Any, *args: Any) -> Any:
    """Run ``target(*args, queue)`` in a fresh process; its result."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, queue))
    proc.start()
    result = queue.get()
    proc.join()
    return result


def rows_per_tp() -> float:
    """Trace rows per tp_max of the traced config (from a short run)."""
    from wospp_des.experiment.one_run import run_one
    from wospp_des.experiment.validate import parse_config

    out = run_one(next(parse_config(TRACED.format(tp=10)).runs()))
    assert out.trace is not None and not isinstance(out.trace, str)
    return len(out.trace) / 10


def table_runs(counts: tuple[int, ...]) -> None:
    """Driver RSS growth of an in-process sweep, with and without collections."""
    print("in-process sweep (--workers 1): driver RSS growth")
    print(
        f"{'runs':>5}  {'before: RSS growth':>19}  {'after: RSS growth':>18}  "
        f"{'KiB/run before':>14}  {'after':>6}  {'CPU after/before':>16}"
    )
    for runs in counts:
        grow_before, cpu_before, _ = measure(sweep_case, runs, False, 1)
        grow_after, cpu_after, _ = measure(sweep_case, runs, True, 1)
        print(
            f"{runs:>5}  {grow_before:>15} KiB  {grow_after:>14} KiB  "
            f"{grow_before / runs:>14.1f}  {grow_after / runs:>6.1f}  "
            f"{cpu_after / cpu_before:>16.2f}"
        )


def table_workers(counts: tuple[int, ...]) -> None:
    """Driver RSS growth and worker peak RSS of a sweep on two workers."""
    print("\npool sweep (--workers 2): driver RSS growth, largest worker's peak RSS")
    print(f"{'runs':>5}  {'driver growth':>14}  {'KiB/run':>8}  {'worker peak':>12}")
    for runs in counts:
        grow, _, worker = measure(sweep_case, runs, True, 2)
        print(f"{runs:>5}  {grow:>10} KiB  {grow / runs:>8.1f}  {worker / 1024:>8.0f} MiB")


def table_traces(targets: tuple[int, ...]) -> None:
    """Peak RSS of one traced run, trace kept vs streamed, against the trace length."""
    per_tp = rows_per_tp()
    print(
        f"\none traced run (N = 200, {per_tp:.0f} trace rows per tp_max): peak RSS above "
        "the RSS before the run"
    )
    print(
        f"{'target':>9}  {'rows':>9}  {'kept':>10}  {'B/row':>6}  {'streamed':>10}  "
        f"{'B/row':>6}  {'streamed/kept':>13}  {'wall kept':>9}  {'streamed':>8}"
    )
    for target in targets:
        tp = max(1, round(target / per_tp))
        kept, rows, wall_kept = measure(trace_case, tp, False)
        streamed, rows_s, wall_streamed = measure(trace_case, tp, True)
        assert rows == rows_s, (rows, rows_s)
        print(
            f"{target:>9}  {rows:>9}  {kept / 1024:>6.0f} MiB  {kept * 1024 / rows:>6.0f}  "
            f"{streamed / 1024:>6.0f} MiB  {streamed * 1024 / rows:>6.0f}  "
            f"{streamed / max(kept, 1):>13.2f}  {wall_kept:>8.1f}s  {wall_streamed:>7.1f}s"
        )


def main() -> None:
    """Print the tables (see the module docstring)."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs, shorter traces")
    parser.add_argument("--only", choices=("runs", "workers", "traces"), help="one table")
    args = parser.parse_args()
    counts = (20, 60) if args.quick else (50, 200, 500)
    targets = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    if args.only in (None, "runs"):
        table_runs(counts)
    if args.only in (None, "workers"):
        table_workers(counts)
    if args.only in (None, "traces"):
        table_traces(targets)


if __name__ == "__main__":
    main()
