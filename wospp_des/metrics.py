"""Pure metric functions shared by primitives and analysis."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["circular_mean", "dphi_max", "first_time_stays", "hop_diameter", "phase_spread"]


def circular_mean(angles: Iterable[float]) -> float:
    """Direction of the mean unit vector of ``angles`` (radians), in (-pi, pi].

    The unit vectors are added one by one in the given order (the agents' headings in
    :func:`wospp_des.engine.mobility.mean_bearing` depend on exactly this arithmetic).
    NaN if there are no angles or their unit vectors cancel (resultant length below 1e-9).

    Examples
    --------
    >>> round(math.degrees(circular_mean([math.radians(350), math.radians(10)])), 6)
    0.0
    """
    sx = 0.0
    sy = 0.0
    for a in angles:
        sx += math.cos(a)
        sy += math.sin(a)
    if sx * sx + sy * sy < 1e-18:
        return math.nan
    return math.atan2(sy, sx)


def phase_spread(phases: Iterable[float]) -> float:
    """Length of the smallest arc of the circle that contains all ``phases`` (radians).

    This is the paper's order parameter (section 5.2): the smallest phase interval
    containing all timers, i.e. the largest phase difference within it. It is
    ``2*pi`` minus the largest gap between neighbouring phases on the circle.
    """
    ph = np.sort(np.mod(np.fromiter(phases, dtype=float), 2.0 * math.pi))
    if ph.size <= 1:
        return 0.0
    gaps = np.diff(np.concatenate([ph, [ph[0] + 2.0 * math.pi]]))
    return float(2.0 * math.pi - gaps.max())


def dphi_max(timers: Iterable[float], tp_max: float) -> float:
    """Δφ_max of timer values: phases ``2*pi*t/tp_max``, then :func:`phase_spread`."""
    return phase_spread(2.0 * math.pi * np.fromiter(timers, dtype=float) / tp_max)


def first_time_stays(times: pd.Series | np.ndarray, ok: pd.Series | np.ndarray) -> float:
    """First time from which ``ok`` holds at every later sample; NaN if it never does."""
    ok = np.asarray(ok, dtype=bool)
    t = np.asarray(times, dtype=float)
    if ok.size == 0 or not ok[-1]:
        return math.nan
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def hop_diameter(graph: nx.Graph, exact_up_to: int = 3000) -> int:
    """Hop diameter (longest shortest path) of a connected graph.

    Exact for up to ``exact_up_to`` nodes (breadth-first searches from every node, in
    blocks of 256 sources, by :func:`scipy.sparse.csgraph.shortest_path`); beyond that a
    double-sweep BFS lower bound, which is exact on trees and very close on geometric
    graphs. Directed graphs use out-edges (a wave's reach). On a graph that is not
    (strongly) connected, the longest of the finite shortest paths.
    """
    n = graph.number_of_nodes()
    if n <= 1:
        return 0
    if n <= exact_up_to:
        from scipy.sparse.csgraph import shortest_path

        adj = nx.to_scipy_sparse_array(graph, weight=None, format="csr")
        best = 0.0
        for start in range(0, n, 256):
            sources = np.arange(start, min(start + 256, n))
            dist = shortest_path(
                adj, directed=graph.is_directed(), unweighted=True, indices=sources
            )
            best = max(best, float(dist[np.isfinite(dist)].max()))
        return int(best)
    start = next(iter(graph.nodes))
    far = start
    best = 0
    for _ in range(3):
        dist = nx.single_source_shortest_path_length(graph, far)
        far, best = max(dist.items(), key=lambda kv: kv[1])
    return int(best)
