"""Differential tests: the vector engine gives the SimPy engine's results bit for bit.

Both engines run the same generated inputs (graphs of 2..30 nodes, directed and
undirected, not necessarily connected; timing parameters; every expiry rule; global and
per-edge loss under every ``edge_loss`` rule; constant and per-edge integer delays) and
must give equal traces, metric series, agent tables and summaries, including dtypes.
The differences the engines could have (order of simultaneous events, which pings a
busy receiver drops, timer generations, deferred expiries) all show in the trace.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import EXPIRY_RULES, Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector import VectorSimulation
from wospp_des.errors import ConfigError
from wospp_des.primitives import SizeEstimation, Synchronization

from helpers.vector import PRIMITIVES, assert_same_result, channels, graphs, timing


def both(graph, primitive, horizon, **kw):
    a = Simulation(graph, primitive, **kw).run(horizon)
    b = Simulation(graph, primitive, engine="vector", **kw).run(horizon)
    return a, b


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    g=graphs(),
    p=timing,
    c=channels,
    seed=st.integers(0, 2**40),
    horizon=st.integers(0, 300),
    trace=st.booleans(),
)
def test_vector_engine_matches_simpy(name, g, p, c, seed, horizon, trace):
    """Both engines agree; without a trace the vector engine takes its fast paths."""
    cls, options = PRIMITIVES[name]
    if options.get("correct") and p["tp_max"] <= p["t_activate"] + p["t_ref"] + 5:
        p = {**p, "tp_max": p["t_activate"] + p["t_ref"] + 6}
    a, b = both(
        g,
        cls,
        horizon,
        params=Params(**p),
        channel=ChannelSpec(**c),
        seed=seed,
        trace=trace,
        sample_every=max(1, p["tp_max"] // 4),
        options=options,
    )
    assert_same_result(a, b)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**40),
    every=st.sampled_from([0.5, 1, 3, 7.25]),
    horizon=st.sampled_from([0, 1, 50, 99.5, "3 tp_max"]),
)
def test_sampling_and_horizon_forms_match(seed, every, horizon):
    g = nx.random_geometric_graph(20, 0.35, seed=3)
    a, b = both(
        g,
        Synchronization,
        horizon,
        params=Params(t_ref=2, tp_max=30),
        seed=seed,
        sample_every=every,
    )
    assert_same_result(a, b)


def test_a_long_run_without_trace_matches():
    """Figure-8-like run (N = 50) over 5 tp_max: summaries and series equal."""
    g = nx.random_geometric_graph(50, 0.25, seed=5)
    a, b = both(g, SizeEstimation, "5 tp_max", params=Params(t_ref=5, tp_max=300), seed=11)
    assert_same_result(a, b)
    assert a.summary["relays"] > 1000  # the run did something


def test_uniform_arrays_is_uniform_position_by_position():
    key = keyed.Keys(9).loss
    s = np.array([0, 3, 2**40, 7])
    r = np.array([5, 0, 1, 2**33])
    got = keyed.uniform_arrays(key, s, 123, r)
    want = [keyed.uniform(key, int(a), 123, int(c)) for a, c in zip(s, r, strict=True)]
    assert got.tolist() == want
    assert keyed.uniform_arrays(key, 4, r).tolist() == keyed.uniform_array(key, (4,), r).tolist()


def test_vector_engine_returns_its_simulation():
    g = nx.path_graph(3)
    assert isinstance(Simulation(g, SizeEstimation, engine="vector"), VectorSimulation)
    assert isinstance(Simulation(g, SizeEstimation), Simulation)
    with pytest.raises(ConfigError, match=r"experiment\.engine"):
        Simulation(g, SizeEstimation, engine="numba")


@pytest.mark.parametrize(
    ("kwargs", "graph_attrs", "match"),
    [
        (
            {"channel": ChannelSpec(delay={"dist": "uniform", "low": 0, "high": 2})},
            {},
            "channel.delay.*continuous",
        ),
        ({"channel": ChannelSpec(delay=1.5)}, {}, "channel.delay"),
        ({"channel": ChannelSpec(delay=1.0)}, {}, "channel.delay"),
        ({}, {"delay": 0.5}, "channel.delay.*edge"),
        ({"params": Params(t_ref=5.0)}, {}, "params.t_ref"),
        ({"params": Params(t_activate=0.5)}, {}, "params.t_activate"),
    ],
)
def test_unsupported_inputs_are_refused_by_name(kwargs, graph_attrs, match):
    g = nx.path_graph(4)
    for u, v in g.edges:
        g.edges[u, v].update(graph_attrs)
    kwargs = {"primitive": Synchronization, **kwargs}
    prim = kwargs.pop("primitive")
    with pytest.raises(ConfigError, match=match):
        Simulation(g, prim, engine="vector", **kwargs)


def test_locomotion_and_shared_clocks_are_refused():
    from wospp_des.primitives import get

    g = nx.random_geometric_graph(5, 0.9, seed=1)
    with pytest.raises(ConfigError, match="locomotion"):
        Simulation(g, get("aggregation"), engine="vector")
    import simpy

    with pytest.raises(ConfigError, match="engine"):
        Simulation(g, SizeEstimation, engine="vector", env=simpy.Environment())


DIRECTIONAL = {
    "swarm_center": {},
    "swarm_center_per_cycle": {"per_cycle": True},
    "localize_object": {"sense_radius": 0.4},
    "periphery": {},
    "periphery_random": {"orientation": "random", "bins": 6},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(DIRECTIONAL))
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(2, 30),
    radius=st.floats(0.2, 0.8),
    graph_seed=st.integers(0, 2**31),
    directed=st.booleans(),
    p=timing,
    noise=st.sampled_from([0.0, 0.3, 2.5]),
    sectors=st.sampled_from([0, 3, 4, 8]),
    p_loss=st.sampled_from([0.0, 0.3]),
    delay=st.integers(0, 2),
    seed=st.integers(0, 2**40),
)
def test_directional_primitives_match(
    name, n, radius, graph_seed, directed, p, noise, sectors, p_loss, delay, seed
):
    from wospp_des.primitives import get

    g = nx.random_geometric_graph(n, radius, seed=graph_seed)
    if directed:
        g = g.to_directed()
        rng = np.random.default_rng(graph_seed)
        g.remove_edges_from([e for e in list(g.edges) if rng.random() < 0.3])
    prim = get(name.split("_per")[0].replace("_random", ""), **DIRECTIONAL[name])
    a, b = both(
        g,
        prim,
        200,
        params=Params(**p),
        channel=ChannelSpec(p_loss=p_loss, delay=delay, noise=noise, sectors=sectors),
        seed=seed,
        trace=True,
        sample_every=max(1, p["tp_max"] // 3),
    )
    assert_same_result(a, b)


def test_step_by_step_driving_is_refused():
    sim = Simulation(nx.path_graph(3), SizeEstimation, engine="vector")
    with pytest.raises(ConfigError, match="one go"):
        sim.start(10)
    with pytest.raises(ConfigError, match="one go"):
        sim.step()


@pytest.mark.parametrize("name", ["synchronization", "leader_election", "size_estimation"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reentries_match_on_a_directed_ring_with_delay(name, seed):
    """A wave outruns its refractory period around a 4-node one-way ring and re-enters.

    The ring's round trip (4 hops of delay 2) exceeds t_ref + t_activate = 2, so every
    wave comes back to its initiator: both engines must count the same re-entries.
    """
    g = nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 0)])
    prim, opts = PRIMITIVES[name]
    a, b = both(
        g,
        prim,
        "10 tp_max",
        params=Params(tp_max=20, t_ref=1, t_activate=1),
        channel=ChannelSpec(delay=2),
        seed=seed,
        options=opts,
        trace=True,
    )
    assert a.summary["reentries"] > 0
    assert a.summary["waves_reentrant"] > 0
    assert_same_result(a, b)


@pytest.mark.parametrize("name", ["synchronization", "leader_election"])
def test_reentries_match_on_intel_lab_with_delay(name):
    """Intel Lab's one-way links with delay 1 let waves come back; the counts agree."""
    from wospp_des.topology import load_dataset

    g = load_dataset("intel_lab")
    prim, opts = PRIMITIVES[name]
    a, b = both(
        g,
        prim,
        "10 tp_max",
        params=Params(tp_max=20, t_ref=1, t_activate=1),
        channel=ChannelSpec(delay=1),
        seed=3,
        options=opts,
    )
    assert a.summary["reentries"] > 0
    assert a.summary["waves_reentrant"] > 0
    assert_same_result(a, b)


@pytest.mark.parametrize("few", [0, 1000])
@pytest.mark.parametrize("delay", [1, 3])
def test_reentries_match_when_agents_overflow_their_wave_slots(monkeypatch, delay, few):
    """With one wave slot per agent and pruning at every doubling, counts still agree.

    ``few`` sends every batch down the array path (0) or the agent-by-agent one (1000).

    Intel Lab with short timers keeps several waves alive per agent at once, so
    memberships move to the overflow set and are pruned from it; a membership lost on
    the way would hide a re-entry, one kept wrongly would invent one.
    """
    from wospp_des.engine.vector import waves
    from wospp_des.topology import load_dataset

    monkeypatch.setattr(waves, "SLOTS", 1)
    monkeypatch.setattr(waves, "_FEW", few)
    monkeypatch.setattr(waves, "_MIN_PRUNE", 1)
    moved = []
    prune = waves.WaveTable._prune

    def counting_prune(self, t):
        moved.append(len(self._over))
        prune(self, t)

    monkeypatch.setattr(waves.WaveTable, "_prune", counting_prune)
    g = load_dataset("intel_lab")
    a, b = both(
        g,
        Synchronization,
        "10 tp_max",
        params=Params(tp_max=20, t_ref=1, t_activate=1),
        channel=ChannelSpec(delay=delay),
        seed=3,
    )
    assert len(moved) >= 3
    assert a.summary["reentries"] > 0
    assert_same_result(a, b)


@pytest.mark.parametrize("few", [0, 10**6])
@pytest.mark.parametrize("expiry", EXPIRY_RULES)
@pytest.mark.parametrize("name", ["size_estimation_correct", "synchronization", "swarm_center"])
def test_small_instant_paths_match_the_array_paths(monkeypatch, name, expiry, few):
    """Instants with few broadcasts (adjacency lists), one expiring timer (scalars) and
    few draws (scalar keyed draws).

    ``few`` sends every instant and every draw down the array path (0) or the list and
    scalar paths (10**6); both must give the SimPy engine's results on a figure-9-like
    swarm (delay 0, no loss, no trace), including the pings swarm_center's Relay reads,
    under every expiry rule.
    """
    from wospp_des.engine.vector import core as vsim
    from wospp_des.engine.vector import phases
    from wospp_des.primitives import get

    monkeypatch.setattr(phases, "_FEW_SENDERS", few)
    monkeypatch.setattr(phases, "_ONE_TIMER", min(few, 1))
    monkeypatch.setattr(vsim, "_FEW_DRAWS", few)
    if name == "swarm_center":
        prim, opts = get("swarm_center"), {}
    else:
        prim, opts = PRIMITIVES[name]
    g = nx.random_geometric_graph(40, 0.3, seed=4)
    a, b = both(
        g, prim, "6 tp_max", params=Params(t_ref=3, tp_max=60, expiry=expiry), seed=5, options=opts
    )
    assert a.summary["relays"] > 100  # waves went through the swarm
    assert_same_result(a, b)


def test_first_pings_are_each_receivers_first_occurrence():
    """The reversed assignment of ``_first_pings`` relies on numpy assigning repeated
    indices in order; checked against ``np.unique`` on pings with many repeats."""
    vs = VectorSimulation(nx.path_graph(60), SizeEstimation)
    rng = np.random.default_rng(3)
    for size in (1, 7, 5000):
        recv = rng.integers(0, 60, size)
        _, first = np.unique(recv, return_index=True)
        assert vs._first_pings(recv).tolist() == sorted(first.tolist())
