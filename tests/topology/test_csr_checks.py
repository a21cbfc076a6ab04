"""Generating and validating a geometric topology reads its arrays, not networkx dicts."""

from __future__ import annotations

import pickle

import networkx as nx
import numpy as np
import pytest

from wospp_des.engine.csr import CSRGraph, graph_from_pairs, is_connected, pair_components
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import TopologyError
from wospp_des.primitives import SizeEstimation
from wospp_des.topology.generators import (
    _disc_points,
    geometric_pairs,
    random_disc,
    random_geometric,
    two_clusters,
)
from wospp_des.topology.kinds import build_topology
from wospp_des.topology.validate import validate_graph


def built_copy(g: CSRGraph) -> nx.Graph:
    """The same graph as plain networkx dictionaries, from the same arrays."""
    pairs = g.edge_pairs()
    assert pairs is not None
    return graph_from_pairs(g.positions().copy(), pairs, g.graph["range"])


def partition(labels: np.ndarray) -> set[frozenset[int]]:
    """Components as a set of node sets, from one label per node."""
    comps: dict[int, set[int]] = {}
    for v, c in enumerate(labels.tolist()):
        comps.setdefault(c, set()).add(v)
    return {frozenset(c) for c in comps.values()}


@pytest.mark.parametrize(
    "spec",
    [
        {"kind": "random_disc", "n": 50, "radius": 1.0},
        {"kind": "random_disc", "n": 30, "radius": 2.5, "seed": 4},
        {"kind": "geometric", "n": 400, "mean_degree": 14},
        {"kind": "geometric", "n": 400, "mean_degree": 2, "on_disconnected": "keep"},
    ],
)
def test_build_topology_leaves_a_lazy_graph_unbuilt(spec):
    g = build_topology(spec, rng=np.random.default_rng(7))
    assert isinstance(g, CSRGraph) and not g.built
    assert g.graph["kind"] == spec["kind"]
    again = validate_graph(g, on_disconnected=spec.get("on_disconnected", "fail"))
    assert again is g and not g.built


def test_components_from_the_arrays_agree_with_networkx():
    """Mean degrees 1..12 on 1..299 agents give both connected and disconnected graphs."""
    seen = set()
    for seed in range(60):
        rng = np.random.default_rng(seed)
        mean_degree = 1.0 + 11.0 * rng.random()
        n = int(rng.integers(1, 300))
        g = random_geometric(n, rng=rng, mean_degree=mean_degree, torus=seed % 3 == 0 and n > 40)
        h = built_copy(g)
        pairs = g.edge_pairs()
        assert pairs is not None
        count, labels = pair_components(n, pairs)
        assert count == g.component_count() == nx.number_connected_components(h)
        assert partition(labels) == {frozenset(c) for c in nx.connected_components(h)}
        assert is_connected(g) == nx.is_connected(h)
        shuffled = pairs[rng.permutation(len(pairs))][:, ::-1]  # the unsorted way in
        assert partition(pair_components(n, shuffled)[1]) == partition(labels)
        assert not g.built
        seen.add(count == 1)
    assert seen == {True, False}


def test_components_of_graphs_without_edges_or_nodes():
    assert pair_components(0, np.empty((0, 2), dtype=np.intp))[0] == 0
    assert pair_components(5, np.empty((0, 2), dtype=np.intp))[0] == 5
    assert is_connected(CSRGraph(np.zeros((1, 2)), np.empty((0, 2), dtype=np.intp)))


def test_built_and_plain_graphs_are_answered_by_networkx():
    g = CSRGraph(np.array([[0.0, 0.0], [5.0, 0.0]]), np.empty((0, 2), dtype=np.intp))
    assert not is_connected(g)
    g.add_edge(0, 1)  # builds: the arrays no longer describe the graph
    assert g.built and g.component_count() is None and g.edge_pairs() is None
    assert is_connected(g) and is_connected(nx.path_graph(3))
    assert not is_connected(nx.empty_graph(2))


@pytest.mark.parametrize("n, radius", [(10, 1.0), (40, 2.0), (60, 3.34), (100, 1.0)])
def test_random_disc_draws_as_with_networkx_connectivity(n, radius):
    """The same positions and edges as the loop that asked networkx, and the same draws."""
    for seed in range(25):
        rng, ref_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        g = random_disc(n, radius, rng=rng)
        while True:
            pts = _disc_points(n, radius, ref_rng)
            h = graph_from_pairs(pts, geometric_pairs(pts, 1.0), 1.0)
            if nx.is_connected(h):
                break
        assert np.array_equal(g.positions(), pts)
        assert not g.built
        assert list(g.edges) == list(h.edges)
        assert rng.random() == ref_rng.random()


def test_two_clusters_is_unchanged_by_the_array_check():
    for seed in range(20):
        g = two_clusters(12, 15, 1.2, 3.3, rng=np.random.default_rng(seed))
        assert g.graph["joined"] == nx.is_connected(nx.Graph(g.edges))


def lazy_and_built(pts: np.ndarray, pairs: np.ndarray) -> tuple[CSRGraph, nx.Graph]:
    g = CSRGraph(pts, pairs, 1.0)
    return g, graph_from_pairs(pts, pairs, 1.0)


def message(g: nx.Graph, **kw: object) -> str:
    with pytest.raises(TopologyError) as err:
        validate_graph(g, source="test", **kw)
    return str(err.value)


def test_validation_of_a_disconnected_lazy_graph_says_what_the_built_one_says():
    for seed in range(20):
        g = random_geometric(
            150, rng=np.random.default_rng(seed), mean_degree=1.0 + seed % 4
        )  # 150 agents of mean degree 1..4: disconnected
        h = built_copy(g)
        assert message(g) == message(h)
        h_largest = validate_graph(h, on_disconnected="largest")
        g_largest = validate_graph(g, on_disconnected="largest")
        assert list(g_largest.edges) == list(h_largest.edges)
        assert g_largest.graph["dropped"] == h_largest.graph["dropped"]
        assert validate_graph(g, on_disconnected="keep") is g


def test_validation_of_a_bad_lazy_graph_says_what_the_built_one_says():
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    line = np.array([[0, 1], [1, 2]])
    bad_pos = pts.copy()
    bad_pos[1, 1] = np.nan
    cases = [
        (bad_pos, line),
        (np.where(pts == 1.0, np.inf, pts), line),
        (pts, np.array([[0, 1], [1, 1], [1, 2]])),  # a self-loop
    ]
    for p, pairs in cases:
        g, h = lazy_and_built(p, pairs)
        assert message(g) == message(h)
        assert message(g, on_disconnected="keep") == message(h, on_disconnected="keep")
    g = CSRGraph(np.zeros((0, 2)), np.empty((0, 2), dtype=np.intp))
    assert message(g) == message(nx.Graph())


def test_both_engines_run_the_same_lazy_topology_and_the_vector_one_leaves_it_unbuilt():
    g = build_topology(
        {"kind": "random_disc", "n": 60, "radius": 1.5}, rng=np.random.default_rng(5)
    )
    kw = {"params": Params(t_ref=5, tp_max=100), "seed": 3}
    b = Simulation(g, SizeEstimation, engine="vector", **kw).run(400)
    assert not g.built
    a = Simulation(g, SizeEstimation, **kw).run(400)
    assert g.built
    assert a.summary == b.summary
    assert a.metrics.equals(b.metrics)


def test_the_kept_count_travels_with_a_pickle_and_goes_with_the_build():
    g = random_geometric(200, rng=np.random.default_rng(3), mean_degree=3)
    count = g.component_count()
    assert count is not None and count > 1
    p = pickle.loads(pickle.dumps(g))
    assert p.component_count() == count and not p.built
    g.add_edges_from((0, v) for v in range(1, 200))  # builds, then joins everything
    assert g.component_count() is None and is_connected(g)
