"""Driver memory against the number of runs of an in-process sweep (``--workers 1``).

A finished simulation is a web of reference cycles that the cyclic collector's oldest
generation reaches only rarely, so without a collection between runs the driver's
resident memory grows with every run. This runs a tiny config for 50, 200 and 500 runs,
each count in a fresh process, and prints the resident set size (``VmRSS``) after the
sweep minus before it, with the collection between runs (``after``, the runner as it
is) and without it (``before``, ``gc.collect`` of the in-process executor replaced by a no-op), and
the ratio of the sweep's CPU time with and without, to show what the collections cost
(CPU time, not wall time, so that other work on the machine does not blur it).

Usage::

    python benchmarks/memory.py            # 50, 200, 500 runs
    python benchmarks/memory.py --quick    # 20, 60 runs
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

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


def rss_kb() -> int:
    """Resident set size of this process in KiB (Linux ``/proc/self/status``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def case(runs: int, collect: bool, queue: mp.Queue) -> None:
    import wospp_des.experiment.executors as executors
    import wospp_des.experiment.runner as runner
    from wospp_des.experiment.validate import load_config

    if not collect:
        executors.gc = type("NoGC", (), {"collect": staticmethod(lambda: 0)})
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "tiny.toml"
        config.write_text(CONFIG.format(seeds=runs), encoding="utf-8")
        exp = load_config(config)
        # a warm-up sweep, so that imports and caches are not counted
        warm = Path(tmp) / "warm.toml"
        warm.write_text(CONFIG.format(seeds=5).replace('"tiny"', '"warm"'), encoding="utf-8")
        runner.run_experiment(load_config(warm), Path(tmp) / "w", workers=1, progress=False)
        start = rss_kb()
        t0 = time.process_time()
        runner.run_experiment(exp, Path(tmp) / "out", workers=1, progress=False)
        queue.put((rss_kb() - start, time.process_time() - t0))


def measure(runs: int, collect: bool) -> tuple[int, float]:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=case, args=(runs, collect, queue))
    proc.start()
    result = queue.get()
    proc.join()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 and 60 runs")
    args = parser.parse_args()
    counts = (20, 60) if args.quick else (50, 200, 500)
    print(
        f"{'runs':>5}  {'before: RSS growth':>19}  {'after: RSS growth':>18}  "
        f"{'KiB/run before':>14}  {'after':>6}  {'CPU after/before':>16}"
    )
    for runs in counts:
        grow_before, cpu_before = measure(runs, collect=False)
        grow_after, cpu_after = measure(runs, collect=True)
        print(
            f"{runs:>5}  {grow_before:>15} KiB  {grow_after:>14} KiB  "
            f"{grow_before / runs:>14.1f}  {grow_after / runs:>6.1f}  "
            f"{cpu_after / cpu_before:>16.2f}"
        )


if __name__ == "__main__":
    main()
