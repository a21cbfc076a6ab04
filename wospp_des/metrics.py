"""Pure metric functions shared by primitives and analysis."""

from __future__ import annotations

import math
from collections.abc import Iterable

import networkx as nx
import numpy as np
import pandas as pd

__all__ = ["dphi_max", "first_time_stays", "hop_diameter", "phase_spread"]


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

    Exact for up to ``exact_up_to`` nodes; beyond that a double-sweep BFS lower bound,
    which is exact on trees and very close on geometric graphs. Directed graphs use
    out-edges (a wave's reach).
    """
    if graph.number_of_nodes() <= 1:
        return 0
    if graph.number_of_nodes() <= exact_up_to:
        return max(max(d.values()) for _, d in nx.all_pairs_shortest_path_length(graph))
    start = next(iter(graph.nodes))
    far = start
    best = 0
    for _ in range(3):
        dist = nx.single_source_shortest_path_length(graph, far)
        far, best = max(dist.items(), key=lambda kv: kv[1])
    return int(best)
