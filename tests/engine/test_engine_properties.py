"""Property tests on random connected graphs, and determinism of whole runs."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd
from hypothesis import given, settings
from hypothesis import strategies as st

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.primitives import SizeEstimation, Synchronization
from wospp_des.testing import (
    assert_every_wave_complete,
    assert_no_hearing_while_busy,
    assert_relays_follow_broadcasts,
    run_traced,
)
from wospp_des.topology import random_disc

from helpers.primitives import OneShot


@st.composite
def connected_graphs(draw, max_nodes=12):
    """A random tree plus random extra edges: connected by construction."""
    n = draw(st.integers(2, max_nodes))
    parents = [draw(st.integers(0, i - 1)) for i in range(1, n)]
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from((i, p) for i, p in zip(range(1, n), parents, strict=True))
    extra = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=2 * n))
    g.add_edges_from((a, b) for a, b in extra if a != b)
    return g


@settings(max_examples=40, deadline=None)
@given(g=connected_graphs(), seed=st.integers(0, 2**32), t_ref=st.integers(0, 6))
def test_no_agent_hears_while_active_or_refractory(g, seed, t_ref):
    res = run_traced(g, "size_estimation", 150, t_ref=t_ref, tp_max=20, seed=seed)
    assert_no_hearing_while_busy(res.trace)


@settings(max_examples=40, deadline=None)
@given(g=connected_graphs(), seed=st.integers(0, 2**32), data=st.data())
def test_every_hear_follows_a_neighbours_broadcast_by_the_link_delay(g, seed, data):
    dg = g.to_directed()
    for u, v in dg.edges:
        dg.edges[u, v]["delay"] = data.draw(st.integers(0, 3))
    res = run_traced(dg, "size_estimation", 150, t_ref=4, tp_max=25, seed=seed)
    assert_relays_follow_broadcasts(res.trace, dg, delay=lambda s, r: dg.edges[s, r]["delay"])


@settings(max_examples=40, deadline=None)
@given(g=connected_graphs(), data=st.data())
def test_lossless_wave_reaches_all_at_hop_distance(g, data):
    src = data.draw(st.sampled_from(sorted(g.nodes)))
    diameter = nx.diameter(g)
    t0 = 2
    res = run_traced(
        g, OneShot, 3 * diameter + 10, options={"start": {src: t0}}, t_ref=diameter + 1
    )
    assert_every_wave_complete(res)
    relays = res.trace[res.trace["event"] == "relay"].set_index("agent")["time"]
    hops = nx.single_source_shortest_path_length(g, src)
    assert len(relays) == g.number_of_nodes() - 1
    for agent, t in relays.items():
        assert t == t0 + hops[agent], f"agent {agent} relayed at {t}, hop distance {hops[agent]}"


def _trace(seed, p_loss=0.2):
    g = random_disc(30, 2.5, rng=np.random.default_rng(1))
    return run_traced(g, "size_estimation", 600, t_ref=5, tp_max=100, seed=seed, p_loss=p_loss)


def test_same_seed_same_trace_and_different_seeds_differ():
    a, b, c = _trace(11), _trace(11), _trace(12)
    pd.testing.assert_frame_equal(a.trace, b.trace)
    pd.testing.assert_frame_equal(a.metrics, b.metrics)
    assert a.summary == b.summary
    assert not a.trace.equals(c.trace)


def test_interleaved_simulations_match_sequential_ones():
    g = random_disc(25, 2.0, rng=np.random.default_rng(4))

    def make(seed):
        return Simulation(
            g,
            Synchronization,
            params=Params(t_ref=8, tp_max=60),
            channel=ChannelSpec(p_loss=0.1),
            seed=seed,
            trace=True,
            sample_every=5,
        )

    alone = [make(s).run(400) for s in (1, 2)]
    sims = [make(1), make(2)]
    for s in sims:
        s.start(400)
    while True:
        stepped = [s.step() for s in sims]  # advance every simulation by one event
        if not any(stepped):
            break
    together = [s.finish() for s in sims]
    for x, y in zip(alone, together, strict=True):
        pd.testing.assert_frame_equal(x.trace, y.trace)
        pd.testing.assert_frame_equal(x.metrics, y.metrics)


def test_keyed_draws_scalar_and_vector_agree():
    keys = keyed.Keys(123)
    xs = np.arange(50, dtype=np.uint64)
    vec = keyed.uniform_array(keys.loss, (7, 99), xs)
    scal = [keyed.uniform(keys.loss, 7, 99, int(x)) for x in xs]
    assert vec.tolist() == scal
    assert min(scal) >= 0.0 and max(scal) < 1.0


def test_loss_draws_independent_of_broadcast_order():
    """The loss outcome of one link and ping is a function of (sender, receiver, time)."""
    keys = keyed.Keys(5)
    u = keyed.uniform(keys.loss, 3, keyed.time_key(17.0), 9)
    assert u == keyed.uniform(keys.loss, 3, keyed.time_key(17), 9)
    assert keyed.time_key(17.5) != keyed.time_key(17)


def test_loss_rate_matches_p_loss():
    g = random_disc(40, 2.5, rng=np.random.default_rng(2))
    res = Simulation(
        g,
        SizeEstimation,
        params=Params(t_ref=5, tp_max=50),
        channel=ChannelSpec(p_loss=0.3),
        seed=9,
    ).run(2000)
    frac = res.summary["pings_lost"] / res.summary["pings_sent"]
    assert abs(frac - 0.3) < 0.02, frac


def test_results_do_not_depend_on_the_order_of_simultaneous_events():
    """Shuffling the processing order within every instant changes nothing.

    Simultaneous broadcasts, receivers and timer expiries are processed in a random
    order (a kernel test hook); with keyed draws and the canonical sender order the
    summary, the metrics and the set of trace rows stay identical.
    """
    g = random_disc(40, 2.5, rng=np.random.default_rng(3))

    def run(shuffle):
        sim = Simulation(
            g,
            SizeEstimation,
            params=Params(t_ref=5, tp_max=60),
            channel=ChannelSpec(p_loss=0.2, delay={"dist": "uniform_int", "low": 0, "high": 2}),
            seed=8,
            trace=True,
            sample_every=10,
        )
        if shuffle is not None:
            sim.kernel.tie_shuffle = np.random.default_rng(shuffle)
        return sim.run(900)

    base = run(None)
    cols = list(base.trace.columns)
    key = base.trace.sort_values(cols, kind="stable").reset_index(drop=True)
    for s in (1, 2):
        other = run(s)
        assert other.summary == base.summary
        pd.testing.assert_frame_equal(other.metrics, base.metrics)
        pd.testing.assert_frame_equal(
            other.trace.sort_values(cols, kind="stable").reset_index(drop=True), key
        )
