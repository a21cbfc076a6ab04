"""Benchmark: build time of random geometric graphs (k-d tree index vs networkx build).

Run::

    python benchmarks/topology.py            # 10^4, 10^5, 10^6 agents, mean degree 10
    python benchmarks/topology.py --sizes 10000 100000 --mean-degree 6 --square

For each size it prints the time to find the neighbour pairs with the k-d tree
(``index``), the time to build the networkx graph with positions (``nx build``), the
total through :func:`wospp_des.topology.random_geometric`, and the edge count.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from wospp_des.topology import random_geometric
from wospp_des.topology.generators import _graph_from_pairs, geometric_pairs


def bench(n: int, mean_degree: float, torus: bool, seed: int) -> dict[str, float]:
    """Time one build of ``n`` agents; returns the timings and counts.

    Parameters
    ----------
    n
        Number of agents.
    mean_degree
        Target mean degree (sets the side of the square).
    torus
        Periodic boundaries.
    seed
        Seed of the positions.

    Returns
    -------
    dict
        ``index_s``, ``nx_s``, ``total_s``, ``edges``, ``mean_degree``.
    """
    side = math.sqrt((n - 1) * math.pi / mean_degree)
    pts = np.random.default_rng(seed).random((n, 2)) * side
    t0 = time.perf_counter()
    pairs = geometric_pairs(pts, 1.0, boxsize=side if torus else None)
    t1 = time.perf_counter()
    g = _graph_from_pairs(pts, pairs, 1.0)
    t2 = time.perf_counter()
    edges = g.number_of_edges()
    del g
    t3 = time.perf_counter()
    g = random_geometric(n, mean_degree=mean_degree, torus=torus, rng=np.random.default_rng(seed))
    t4 = time.perf_counter()
    assert g.number_of_edges() == edges
    return {
        "index_s": t1 - t0,
        "nx_s": t2 - t1,
        "total_s": t4 - t3,
        "edges": edges,
        "mean_degree": 2 * edges / n,
    }


def main() -> None:
    """Parse the options, run the sizes and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10**4, 10**5, 10**6])
    parser.add_argument("--mean-degree", type=float, default=10.0)
    parser.add_argument("--square", action="store_true", help="square instead of torus")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    shape = "square" if args.square else "torus"
    print(f"random_geometric, {shape}, target mean degree {args.mean_degree:g}, r = 1")
    print(
        f"{'agents':>10} {'index s':>9} {'nx build s':>11} {'total s':>9} {'edges':>10} {'deg':>6}"
    )
    for n in args.sizes:
        res = bench(n, args.mean_degree, not args.square, args.seed)
        print(
            f"{n:>10} {res['index_s']:>9.2f} {res['nx_s']:>11.2f} {res['total_s']:>9.2f} "
            f"{res['edges']:>10} {res['mean_degree']:>6.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
