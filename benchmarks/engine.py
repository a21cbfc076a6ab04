"""Engine throughput: size estimation on random geometric graphs (mean degree ~10).

For N = 1,000, 10,000 and 100,000 agents (t_ref = 5, tp_max = 1000) this prints wall
time, relays per second, ping deliveries per second (pings put on links) and the peak
memory of the process that ran the case, for

* ``wospp-des``: the engine (bulk delivery, one wake-up event per agent and relay), and
* ``naive``: a straightforward SimPy model of the same job that schedules one SimPy
  event per neighbour per ping and waits on ``AnyOf(timer, ping)`` conditions,

and the ratio of their relay rates on the same graph and horizon. Each case runs in a
fresh process so peak memory is its own.

With ``--engines`` it compares, on the same job, graph and horizon (5 tp_max) at
N = 50, 1,000, 10,000 and 100,000: the SimPy engine, the vector engine
(``engine="vector"``, with a check that both give the same summary), a numpy
time-step loop (``baselines/numpy_loop.py``) and an idiomatic Mesa model
(``baselines/mesa_model.py``, only with the ``bench`` extra installed; skipped with a
note otherwise), and prints the vector engine's relay rate over each of theirs.
``--million`` adds the vector engine alone at N = 1,000,000 for 5 tp_max (graph,
set-up and run times, and peak memory). ``--memory`` fits the vector engine's memory
(graph included) to bytes per agent and per edge from N = 100,000 and 200,000 at mean
degree 10 and N = 100,000 at mean degree 20.

Usage::

    python benchmarks/engine.py            # the full table (several minutes)
    python benchmarks/engine.py --quick    # small horizons, for a smoke run
    python benchmarks/engine.py --engines [--million]   # engines and baselines
    python benchmarks/engine.py --engines --sizes 10000 100000 --models numpy --repeats 3
    python benchmarks/engine.py --memory   # vector engine: bytes per agent and per edge

Run it on an otherwise idle machine; the figures are wall-clock.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import resource
import time

import numpy as np
import simpy

from wospp_des import Params, Simulation
from wospp_des.primitives import SizeEstimation
from wospp_des.topology.generators import geometric_graph

T_REF = 5
TP_MAX = 1000


def make_graph(n: int, seed: int = 1, degree: float = 10.0):
    """Random geometric graph in a square sized for mean degree ~``degree`` (range 1)."""
    side = math.sqrt(n * math.pi / degree)
    pts = np.random.default_rng(seed).random((n, 2)) * side
    return geometric_graph(pts, 1.0)


def run_engine(n: int, horizon: float, engine: str = "simpy") -> dict:
    t_graph = time.perf_counter()
    g = make_graph(n)
    t_build = time.perf_counter()
    sim = Simulation(
        g,
        SizeEstimation,
        params=Params(t_ref=T_REF, tp_max=TP_MAX),
        seed=1,
        sample_every=TP_MAX,
        engine=engine,
    )
    t0 = time.perf_counter()
    res = sim.run(horizon)
    wall = time.perf_counter() - t0
    return {
        "relays": res.summary["relays"],
        "pings": res.summary["pings_sent"],
        "wall": wall,
        "build": t0 - t_build,
        "graph": t_build - t_graph,
        "summary": dict(res.summary),
    }


def run_naive(n: int, horizon: float) -> dict:
    """One SimPy event per neighbour per ping; AnyOf(timer, ping) per agent cycle."""
    g = make_graph(n)
    nbrs = [list(g.adj[v]) for v in range(n)]
    env = simpy.Environment()
    rng = np.random.default_rng(1)
    ref_until = [0.0] * n
    active = [False] * n
    wake: list[simpy.Event | None] = [None] * n
    stats = {"relays": 0, "pings": 0}

    def deliver(receiver: int, _ev: simpy.Event) -> None:
        ev = wake[receiver]
        if (
            ev is not None
            and not ev.triggered
            and not active[receiver]
            and env.now >= ref_until[receiver]
        ):
            ev.succeed()

    def agent(i: int):
        count = 0
        timer_at = env.now + int(rng.integers(1, TP_MAX + 1))
        while True:
            wake[i] = env.event()
            timer = env.timeout(max(0.0, timer_at - env.now))
            fired = yield wake[i] | timer
            wake[i] = None
            active[i] = True
            if timer in fired and not wake_hit(fired, timer):
                count = 0  # store the cycle's count (kept simple: the work, not the estimate)
                timer_at = env.now + int(rng.integers(1, TP_MAX + 1))
            else:
                stats["relays"] += 1
                count += 1
            yield env.timeout(1)  # t_activate
            active[i] = False
            ref_until[i] = env.now + T_REF
            for j in nbrs[i]:
                ev = env.timeout(0)
                ev.callbacks.append(lambda e, j=j: deliver(j, e))
            stats["pings"] += len(nbrs[i])
            yield env.timeout(T_REF)

    def wake_hit(fired, timer) -> bool:
        return any(ev is not timer for ev in fired)

    for i in range(n):
        env.process(agent(i))
    t0 = time.perf_counter()
    env.run(until=horizon)
    return {**stats, "wall": time.perf_counter() - t0}


def run_baseline(kind: str, n: int, horizon: float) -> dict:
    """The numpy time-step loop or the Mesa model (``benchmarks/baselines``)."""
    g = make_graph(n)
    if kind == "numpy":
        from baselines import numpy_loop as model
    else:
        from baselines import mesa_model as model
    t0 = time.perf_counter()
    stats = model.run(g, T_REF, TP_MAX, int(horizon))
    return {**stats, "wall": time.perf_counter() - t0}


def have_mesa() -> bool:
    """Whether the Mesa baseline can run (the ``bench`` extra is installed)."""
    try:
        import mesa  # noqa: F401
    except ImportError:
        return False
    return True


def _case(kind: str, n: int, horizon: float, out: mp.Queue) -> None:
    if kind == "naive":
        stats = run_naive(n, horizon)
    elif kind in ("numpy", "mesa"):
        stats = run_baseline(kind, n, horizon)
    else:
        stats = run_engine(n, horizon, "simpy" if kind == "simpy" else "vector")
    stats["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out.put(stats)


def measure(kind: str, n: int, horizon: float) -> dict:
    """Run one case in a fresh process (so its peak memory is its own)."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_case, args=(kind, n, horizon, q))
    p.start()
    stats = q.get()
    p.join()
    return stats


def row(label: str, n: int, horizon: float, s: dict) -> str:
    return (
        f"{label:<10} {n:>8} {horizon:>8.0f} {s['wall']:>8.2f} {s['relays']:>10} "
        f"{s['relays'] / s['wall']:>11.0f} {s['pings'] / s['wall']:>12.0f} {s['peak_mb']:>8.0f}"
    )


def rate(s: dict) -> float:
    return s["relays"] / s["wall"]


def engines(
    scale: float,
    million: bool,
    sizes: list[int] | None = None,
    models: list[str] | None = None,
    repeats: int = 1,
) -> None:
    """The engines and the baselines on the same job, graph and horizon.

    ``sizes`` and ``models`` pick cases of the table (default: all of it), and each
    case runs ``repeats`` times, its models one after the other, so every ratio
    compares runs made moments apart.
    """
    # (N, models): all at 5 tp_max; the slow models sit out the large swarms
    mesa = have_mesa()
    cases = [
        (50, ["simpy", "vector", "numpy", "mesa"]),
        (1000, ["simpy", "vector", "numpy", "mesa"]),
        (10000, ["simpy", "vector", "numpy"]),
        (100000, ["vector", "numpy"]),
    ]
    if sizes:
        known = dict(cases)
        cases = [(n, known.get(n, ["vector", "numpy"])) for n in sizes]
    if models:
        cases = [(n, [k for k in kinds if k in models or k == "vector"]) for n, kinds in cases]
    cases = [case for case in cases for _ in range(repeats)]
    h = 5 * TP_MAX * scale
    print("size estimation, t_ref=5, tp_max=1000, random geometric graph, mean degree ~10")
    print(f"every model on the same graph and horizon ({h:.0f} steps), run time only")
    if not mesa:
        print("Mesa baseline skipped: mesa is not installed (pip install 'wospp-des[bench]')")
    print("Mesa sits out N = 10,000 and the SimPy engine and Mesa N = 100,000 (hours)")
    print(
        f"{'model':<10} {'N':>8} {'horizon':>8} {'wall s':>8} {'relays':>10} "
        f"{'relays/s':>11} {'pings/s':>12} {'peak MB':>8}"
    )
    for n, kinds in cases:
        got = {}
        for kind in kinds:
            if kind == "mesa" and not mesa:
                continue
            got[kind] = measure(kind, n, h)
            print(row(kind, n, h, got[kind]), flush=True)
        v = rate(got["vector"])
        parts = [f"vector / {k} {v / rate(s):.2f}x" for k, s in got.items() if k != "vector"]
        if "simpy" in got:
            a, b = got["simpy"]["summary"], got["vector"]["summary"]
            same = list(a) == list(b) and all(
                x == y or (x != x and y != y)  # NaN equals NaN here
                for x, y in zip(a.values(), b.values(), strict=True)
            )
            parts.append(f"summaries {'identical' if same else 'DIFFERENT'}")
        print(f"{'ratio':<10} {n:>8}   " + ", ".join(parts), flush=True)
    if million:
        n = 1_000_000
        c = measure("million", n, h)
        print(row("vector", n, h, c), flush=True)
        print(
            f"{'':<10} {n:>8}   graph {c['graph']:.1f} s + set-up {c['build']:.1f} s + "
            f"run {c['wall']:.1f} s, peak {c['peak_mb']:.0f} MB",
            flush=True,
        )


def _memory_case(n: int, degree: float, out: mp.Queue) -> None:
    import tracemalloc

    tracemalloc.start()
    g = make_graph(n, degree=degree)
    sim = Simulation(
        g, SizeEstimation, params=Params(t_ref=T_REF, tp_max=TP_MAX), seed=1, engine="vector"
    )
    sim.run(0.1 * TP_MAX)
    held, peak = tracemalloc.get_traced_memory()
    out.put({"held": held, "peak": peak, "edges": g.number_of_edges()})


def memory() -> None:
    """Bytes per agent and per edge of the vector engine, from three fitted sizes."""
    ctx = mp.get_context("spawn")
    got = {}
    for n, degree in ((100_000, 10.0), (200_000, 10.0), (100_000, 20.0)):
        q = ctx.Queue()
        p = ctx.Process(target=_memory_case, args=(n, degree, q))
        p.start()
        got[n, degree] = q.get()
        p.join()
        r = got[n, degree]
        print(
            f"N={n:>7} degree~{degree:g}: {r['edges']} edges, held {r['held'] / 2**20:.0f} MiB "
            f"after 0.1 tp_max, peak {r['peak'] / 2**20:.0f} MiB (traced allocations)",
            flush=True,
        )
    a, b, c = got[100_000, 10.0], got[200_000, 10.0], got[100_000, 20.0]
    for what in ("held", "peak"):
        per_edge = (c[what] - a[what]) / (c["edges"] - a["edges"])
        per_agent = (b[what] - a[what] - per_edge * (b["edges"] - a["edges"])) / 100_000
        print(f"{what}: {per_agent:.0f} bytes per agent + {per_edge:.0f} bytes per edge")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short horizons (smoke run)")
    ap.add_argument("--engines", action="store_true", help="SimPy engine vs vector engine")
    ap.add_argument("--million", action="store_true", help="with --engines: also N = 10^6")
    ap.add_argument(
        "--sizes", type=int, nargs="+", metavar="N", help="with --engines: only these N"
    )
    ap.add_argument(
        "--models",
        nargs="+",
        choices=["simpy", "numpy", "mesa"],
        help="with --engines: only these besides the vector engine",
    )
    ap.add_argument(
        "--repeats", type=int, default=1, metavar="R", help="with --engines: run each case R times"
    )
    ap.add_argument("--memory", action="store_true", help="vector engine bytes per agent/edge")
    args = ap.parse_args()
    if args.memory:
        memory()
        return
    scale = 0.1 if args.quick else 1.0
    if args.engines:
        engines(scale, args.million, args.sizes, args.models, args.repeats)
        return
    # (N, engine horizon, naive horizon): the naive model is slow, so it runs a shorter
    # horizon; the ratio compares both on the naive horizon.
    cases = [
        (1000, 5 * TP_MAX, 2 * TP_MAX),
        (10000, 5 * TP_MAX, 0.5 * TP_MAX),
        (100000, 0.5 * TP_MAX, 0.05 * TP_MAX),
    ]
    print("size estimation, t_ref=5, tp_max=1000, random geometric graph, mean degree ~10")
    print("the N=100,000 case runs 0.5 tp_max (engine) and 0.05 tp_max (naive), not 5 tp_max")
    hdr = f"{'model':<10} {'N':>8} {'horizon':>8} {'wall s':>8} {'relays':>10} {'relays/s':>11} {'pings/s':>12} {'peak MB':>8}"
    print(hdr)
    for n, h_engine, h_naive in cases:
        h_engine, h_naive = h_engine * scale, h_naive * scale
        e = measure("simpy", n, h_engine)
        print(row("wospp-des", n, h_engine, e), flush=True)
        e2 = measure("simpy", n, h_naive)
        print(row("wospp-des", n, h_naive, e2), flush=True)
        b = measure("naive", n, h_naive)
        print(row("naive", n, h_naive, b), flush=True)
        ratio = (e2["relays"] / e2["wall"]) / (b["relays"] / b["wall"])
        print(
            f"{'ratio':<10} {n:>8}   wospp-des / naive relay rate on {h_naive:.0f} steps: {ratio:.1f}x",
            flush=True,
        )


if __name__ == "__main__":
    main()
