"""Where the vector engine overtakes the SimPy engine: the crossover behind ``"auto"``.

For size estimation and synchronization on random geometric graphs (mean degree
about 10, ``benchmarks/engine.py``'s graphs), t_ref 5, tp_max 100, a horizon of
5 tp_max, it times building and running one simulation (set-up included, the graph
not) at each N on the SimPy engine, on the vector engine with the primitive's vector
form, and on the vector engine running the primitive's code blocks agent by agent (a
subclass asking for them, ``vector_agents = True``), after one small warm-up run per
engine (so that compilation is not counted), checks that the three give the same
summary, and prints the times and the ratios SimPy / vector.

Usage::

    python benchmarks/crossover.py                      # N = 30 ... 3,000
    python benchmarks/crossover.py --sizes 100 1000 --repeats 3

Run it on an otherwise idle machine; the figures are wall-clock (best of repeats).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from engine import make_graph

from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.primitives import SizeEstimation, Synchronization

TP_MAX = 100
HORIZON = 5 * TP_MAX


class _SizeAgents(SizeEstimation):
    """Size estimation with its code blocks run agent by agent on the vector engine."""

    vector_agents = True


class _SyncAgents(Synchronization):
    """Synchronization with its code blocks run agent by agent on the vector engine."""

    vector_agents = True


CASES = {
    "size_estimation": (SizeEstimation, _SizeAgents),
    "synchronization": (Synchronization, _SyncAgents),
}


def timed(graph, cls, engine: str, repeats: int) -> tuple[float, dict]:
    """Best wall time of building and running one simulation; its summary."""
    best, summary = float("inf"), {}
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim = Simulation(graph, cls, params=Params(t_ref=5, tp_max=TP_MAX), seed=1, engine=engine)
        res = sim.run(HORIZON)
        best = min(best, time.perf_counter() - t0)
        summary = {k: v for k, v in res.summary.items() if k != "wall_s"}
    return best, summary


def main() -> None:
    """Print the table of times and ratios."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000, 3000])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    warm = make_graph(50)
    for form, agents in CASES.values():
        for cls, engine in ((form, "simpy"), (form, "vector"), (agents, "vector")):
            timed(warm, cls, engine, 1)
    print(
        f"{'primitive':16} {'N':>6} {'simpy s':>8} {'vector s':>9} {'agents s':>9}"
        f" {'simpy/vector':>13} {'simpy/agents':>13}"
    )
    for name, (form, agents) in CASES.items():
        for n in args.sizes:
            g = make_graph(n)
            ts, a = timed(g, form, "simpy", args.repeats)
            tv, b = timed(g, form, "vector", args.repeats)
            ta, c = timed(g, agents, "vector", args.repeats)
            assert a == b == c, f"{name} N={n}: the engines differ"
            print(
                f"{name:16} {n:>6} {ts:>8.3f} {tv:>9.3f} {ta:>9.3f}"
                f" {ts / tv:>13.2f} {ts / ta:>13.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
