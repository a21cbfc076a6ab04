"""Geometric graphs held as arrays: the same graph as a plain networkx build, built lazily."""

from __future__ import annotations

import pickle

import networkx as nx
import numpy as np
import pytest

from wospp_des.engine.csr import CSRGraph, graph_from_pairs
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.primitives import SizeEstimation
from wospp_des.topology.generators import geometric_pairs, random_geometric


def plain(g: CSRGraph) -> nx.Graph:
    """The graph built the old way, from the same positions."""
    pts = g.positions().copy()
    h = graph_from_pairs(pts, geometric_pairs(pts, g.graph["range"]), g.graph["range"])
    return h


@pytest.mark.parametrize("torus", [False, True])
def test_lazy_graph_equals_the_plain_build_in_order_and_attributes(torus):
    g = random_geometric(300, rng=np.random.default_rng(4), mean_degree=8, torus=torus)
    assert isinstance(g, CSRGraph) and not g.built
    n_edges = g.number_of_edges()
    indptr, indices = g.csr()
    assert not g.built
    if not torus:
        h = plain(g)
        assert list(g.edges) == list(h.edges)
    g_adj = {v: list(g.adj[v]) for v in g}  # builds the dictionaries
    assert g.built and g.csr() is None
    assert n_edges == g.number_of_edges() == len(g.edges)
    # the CSR rows list each node's neighbours in networkx's order
    assert all(list(indices[indptr[v] : indptr[v + 1]]) == g_adj[v] for v in g)
    assert list(g.graph) == ["range", "side", "torus", "name"]
    assert all(isinstance(g.nodes[v]["pos"], tuple) for v in g)
    g.add_edge(0, 1, p_loss=0.5)  # an ordinary graph from now on
    assert g.edges[1, 0]["p_loss"] == 0.5


def test_vector_engine_reads_the_arrays_and_both_engines_agree():
    g = random_geometric(200, rng=np.random.default_rng(2), mean_degree=10)
    kw = {"params": Params(t_ref=5, tp_max=100), "seed": 3}
    b = Simulation(g, SizeEstimation, engine="vector", **kw).run(600)
    assert not g.built
    a = Simulation(g, SizeEstimation, **kw).run(600)
    assert g.built
    c = Simulation(plain(g), SizeEstimation, engine="vector", **kw).run(600)
    assert a.summary == b.summary == c.summary
    assert a.metrics.equals(b.metrics)


def test_copies_and_pickles_are_complete_graphs():
    g = random_geometric(40, rng=np.random.default_rng(1), mean_degree=5)
    p = pickle.loads(pickle.dumps(g))
    assert not p.built and p.number_of_edges() == g.number_of_edges()
    c = g.copy()
    assert list(c.edges) == list(g.edges) and c.graph == g.graph
    assert nx.utils.graphs_equal(p, g)
