"""Shared inputs of the vector engine's differential tests: generated graphs and settings.

Used by ``tests/engine/test_vector_engine.py`` (vector against SimPy) and
``tests/engine/test_vector_batch.py`` (a batch of runs against the runs alone).
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pandas as pd
from hypothesis import strategies as st

from wospp_des.engine.params import EXPIRY_RULES
from wospp_des.primitives import LeaderElection, SizeEstimation, Synchronization

__all__ = ["PRIMITIVES", "assert_same_result", "channels", "graphs", "timing"]

PRIMITIVES = {
    "synchronization": (Synchronization, {}),
    "leader_election": (LeaderElection, {}),
    "size_estimation": (SizeEstimation, {}),
    "size_estimation_window": (SizeEstimation, {"window": 3, "skip_first": True}),
    "size_estimation_correct": (SizeEstimation, {"correct": True, "min_quiet": 2}),
}


def assert_same_result(a, b) -> None:
    """Traces, metrics, agent tables and summaries equal, values and types."""
    if a.trace is None:
        assert b.trace is None
    else:
        pd.testing.assert_frame_equal(a.trace, b.trace)
    pd.testing.assert_frame_equal(a.metrics, b.metrics)
    pd.testing.assert_frame_equal(a.agents, b.agents)
    if a.positions is None:
        assert b.positions is None
    else:
        pd.testing.assert_frame_equal(a.positions, b.positions)
    assert list(a.summary) == list(b.summary)
    for key, x in a.summary.items():
        y = b.summary[key]
        assert type(x) is type(y), (key, x, y)
        same = x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
        assert same, (key, x, y)
    assert a.n_agents == b.n_agents


@st.composite
def graphs(draw, max_nodes=30):
    """A random graph (directed or not), some edges carrying p_loss and delay."""
    n = draw(st.integers(2, max_nodes))
    directed = draw(st.booleans())
    g = nx.DiGraph() if directed else nx.Graph()
    g.add_nodes_from(range(n))
    density = draw(st.floats(0.05, 0.5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    for u in range(n):
        for v in range(n) if directed else range(u + 1, n):
            if u != v and rng.random() < density:
                g.add_edge(u, v)
    edge_loss = draw(st.sampled_from(["none", "some", "all"]))
    edge_delay = draw(st.sampled_from(["none", "some", "all"]))
    for u, v in g.edges:
        if edge_loss == "all" or (edge_loss == "some" and rng.random() < 0.5):
            g.edges[u, v]["p_loss"] = float(rng.choice([0.0, 0.1, 0.5, 1.0]))
        if edge_delay == "all" or (edge_delay == "some" and rng.random() < 0.5):
            g.edges[u, v]["delay"] = int(rng.integers(0, 4))
    return g


timing = st.fixed_dictionaries(
    {
        "t_ref": st.integers(0, 8),
        "tp_max": st.integers(1, 40),
        "t_activate": st.integers(1, 3),
        "expiry": st.sampled_from(EXPIRY_RULES),
    }
)
channels = st.fixed_dictionaries(
    {
        "p_loss": st.sampled_from([0.0, 0.0, 0.2, 0.6]),
        "delay": st.integers(0, 3),
        "edge_loss": st.sampled_from(["combine", "override", "ignore"]),
    }
)
