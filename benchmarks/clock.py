"""SimPy engine speed with and without local clocks, before and after, alternated.

Runs size estimation (1,000 agents, mean degree 10, ``t_ref = 5``, ``tp_max = 1000``,
5 tp_max) and synchronization (the same graph, 20 tp_max) in fresh processes, one
variant after the other in every round, and prints the median CPU seconds of each
variant, its ratio to the first, and the ratio per relay or broadcast (drifting clocks
change the run, so the number of events differs).

Variants: ``before`` (the package found under ``--before``, e.g. a checkout of an
earlier version; left out without it), ``none`` (this tree, no clock), ``clock0``
(``[clock]`` with every key 0), ``drift`` (drift normal, sd 20 ppm) and ``full`` (the
same with ``jitter = 0.5`` and a 32.768 kHz tick at 1 ms); ``before-clock0``,
``before-drift`` and ``before-full`` run those clocks on the ``--before`` package; for
the radio (not in the default list) ``radio0`` (``[radio]`` with every key at its
default), ``superpose`` (``airtime = 0.5``, ``collisions = "superpose"``) and
``destroy`` (the same with ``"destroy"`` and half duplex).

Usage::

    python benchmarks/clock.py --rounds 3
    python benchmarks/clock.py --before /path/to/old/checkout --variants before,none --jobs size --rounds 9
    python benchmarks/clock.py --before /path/to/old/checkout --variants before,none,before-full,full
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

CHILD = r"""
import sys, time, math, json
import numpy as np
sys.path.insert(0, sys.argv[1])
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.params import Params
from wospp_des.primitives import primitive_class
from wospp_des.topology.generators import geometric_graph
tables = {
    "clock0": {"drift_ppm": 0},
    "drift": {"drift_ppm": {"dist": "normal", "sd": 20}},
    "full": {"drift_ppm": {"dist": "normal", "sd": 20}, "jitter": 0.5, "tick": 0.030517578125},
}
radios = {
    "radio0": {},
    "superpose": {"airtime": 0.5, "collisions": "superpose"},
    "destroy": {"airtime": 0.5, "collisions": "destroy", "half_duplex": True},
}
kw = {}
if sys.argv[3] in tables:
    from wospp_des.engine.clock import ClockSpec
    kw["clock"] = ClockSpec.from_dict(tables[sys.argv[3]])
if sys.argv[3] in radios:
    from wospp_des.engine.radio import RadioSpec
    kw["radio"] = RadioSpec.from_dict(radios[sys.argv[3]], None)
n = 1000
side = math.sqrt(n * math.pi / 10)
g = geometric_graph(np.random.default_rng(1).random((n, 2)) * side, 1.0)
name, horizon = {"size": ("size_estimation", 5000), "sync": ("synchronization", 20000)}[sys.argv[2]]
t0 = time.process_time()
sim = Simulation(g, primitive_class(name), params=Params(t_ref=5, tp_max=1000), seed=3, **kw)
r = sim.run(horizon)
s = r.summary
print(json.dumps({"cpu": time.process_time() - t0, "events": s["relays"] + s["broadcasts"]}))
"""


def main() -> None:
    """Run the rounds and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", help="folder holding an earlier wospp_des package")
    parser.add_argument("--variants", default="before,none,clock0,drift,full")
    parser.add_argument("--jobs", default="size,sync")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    variants = [v for v in args.variants.split(",") if not v.startswith("before") or args.before]
    for job in args.jobs.split(","):
        cpu: dict[str, list[float]] = {v: [] for v in variants}
        events: dict[str, int] = {}
        for _ in range(args.rounds):
            for v in variants:
                earlier = v.startswith("before")
                path = args.before if earlier else str(HERE)
                clock = v.removeprefix("before").removeprefix("-") if earlier else v
                out = subprocess.run(
                    [sys.executable, "-c", CHILD, path, job, clock or "none"],
                    capture_output=True,
                    text=True,
                    check=True,
                ).stdout
                d = json.loads(out)
                cpu[v].append(d["cpu"])
                events[v] = d["events"]
        base = statistics.median(cpu[variants[0]])
        per_base = base / events[variants[0]]
        for v in variants:
            med = statistics.median(cpu[v])
            print(
                f"{job:5s} {v:13s} median CPU {med:.3f} s ({len(cpu[v])} runs), "
                f"x{med / base:.2f}; events {events[v]}, x{med / events[v] / per_base:.2f} per event"
            )


if __name__ == "__main__":
    main()
