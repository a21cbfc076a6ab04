"""Wave re-entry: hand-worked traces on both sides of the lossless bound (docs/waves.md).

Conventions: t_activate = 1; the OneShot primitive lets agent 0 initiate once at time 1
and nothing else initiates, so each case has one wave whose every step is worked out by
hand below. The bound says a lossless wave cannot re-enter iff
``t_activate + t_ref > sigma_max`` with ``sigma_max`` the largest
``D(s, u) + w(u, v) - D(s, v)`` over initiators ``s`` and edges ``u -> v``
(hop weight ``w = t_activate + delay``).
"""

from __future__ import annotations

import tracemalloc

import networkx as nx
import pytest

from wospp_des import Params, Simulation
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.primitive import Primitive
from wospp_des.primitives import LeaderElection, SizeEstimation
from wospp_des.testing import events
from wospp_des.topology.summary import reentry_bound


class OneShot(Primitive):
    """Agent 0 initiates once at time 1; nobody else ever initiates."""

    name = "one_shot"

    def setup(self, agent):
        if agent.index == 0:
            agent.set_timer(1)
        else:
            agent.deactivate_timer()

    def initiate(self, agent):
        agent.deactivate_timer()

    def relay(self, agent, pings):
        agent.deactivate_timer()


def directed_ring(n: int) -> nx.DiGraph:
    return nx.cycle_graph(n, create_using=nx.DiGraph)


def line_with_back_edge() -> nx.DiGraph:
    """0 - 1 - 2 - 3 both ways, plus the one-way link 3 -> 0."""
    g = nx.path_graph(4, create_using=nx.DiGraph)
    g.add_edges_from([(1, 0), (2, 1), (3, 2), (3, 0)])
    return g


def run(graph, t_ref, horizon, delay=0, primitive=OneShot, **params):
    sim = Simulation(
        graph,
        primitive,
        params=Params(t_ref=t_ref, tp_max=100, **params),
        channel=ChannelSpec(delay=delay),
        trace=True,
        sample_every=1,
    )
    return sim.run(horizon)


def test_bound_of_the_hand_worked_graphs():
    # Directed ring of 4, delay 0: w = 1, the wave of 0 is back at 0 after 4 hops.
    b = reentry_bound(directed_ring(4))
    assert (b["sigma_max"], b["bound"], b["t_ref_min"]) == (4.0, 3.0, 4)
    # Line 0-1-2-3 with 3 -> 0, delay 1: w = 2, D(0, 3) = 6, back edge 3 -> 0: 6 + 2 - 0.
    b = reentry_bound(line_with_back_edge(), delay=1)
    assert (b["sigma_max"], b["bound"], b["t_ref_min"]) == (8.0, 7.0, 8)
    assert b["initiator"] == 0 and b["edge"] == (3, 0)
    # Undirected line, delay 0: the echo from a neighbour, 2 w = 2, so t_ref > 1.
    assert reentry_bound(nx.path_graph(5))["bound"] == 1.0
    # Undirected, delay 2: 2 (1 + 2) - 1 = 5.
    assert reentry_bound(nx.path_graph(5), delay=2)["bound"] == 5.0


def test_directed_ring_reenters_one_below_the_bound():
    # t_ref = 3: 0 initiates at 1, broadcasts at 2, deaf until 1 + 1 + 3 = 5. Agents 1,
    # 2, 3 relay at 2, 3, 4; 3 broadcasts at 5 and 0 hears it at 5: the wave is back.
    # Then every agent relays every 4 steps: 1 at 6, 2 at 7, 3 at 8, 0 at 9, ...
    res = run(directed_ring(4), t_ref=3, horizon=13)
    acts = events(res.trace, event=("initiate", "relay"))
    assert acts == [
        (1.0, 0, "initiate", None),
        (2.0, 1, "relay", 0),
        (3.0, 2, "relay", 1),
        (4.0, 3, "relay", 2),
        (5.0, 0, "relay", 3),
        (6.0, 1, "relay", 0),
        (7.0, 2, "relay", 1),
        (8.0, 3, "relay", 2),
        (9.0, 0, "relay", 3),
        (10.0, 1, "relay", 0),
        (11.0, 2, "relay", 1),
        (12.0, 3, "relay", 2),
        (13.0, 0, "relay", 3),
    ]
    # 13 activations of 4 agents on one wave: 9 re-entries.
    assert res.summary["reentries"] == 9
    assert res.summary["waves_reentrant"] == 1
    waves = res.waves()
    assert len(waves) == 1
    assert bool(waves["reentrant"].iloc[0]) and int(waves["reentries"].iloc[0]) == 9


def test_directed_ring_does_not_reenter_at_the_bound():
    # t_ref = 4: 0 is deaf until 6; 3's ping arrives at 5: busy, the wave ends.
    res = run(directed_ring(4), t_ref=4, horizon=13)
    assert (5.0, 0, "busy", 3) in events(res.trace, agent=0)
    assert len(events(res.trace, event="relay")) == 3
    assert res.summary["reentries"] == 0 and res.summary["waves_reentrant"] == 0
    assert not res.waves()["reentrant"].any()


@pytest.mark.parametrize(("t_ref", "back"), [(7, True), (8, False)])
def test_line_with_back_edge_and_delay_one(t_ref, back):
    # delay 1, hop 2 steps: 0 initiates at 1; 1, 2, 3 relay at 3, 5, 7; 3 broadcasts at 8
    # and its ping reaches 0 at 9. 0 is deaf until 1 + 1 + t_ref: hears at 9 iff t_ref <= 7.
    # The echoes inside the line (2 -> 1 at 7, deaf until 3 + 1 + t_ref) are never heard.
    res = run(line_with_back_edge(), t_ref=t_ref, horizon=12, delay=1)
    ev0 = events(res.trace, agent=0)
    assert [e[:3] for e in events(res.trace, event="relay")][:3] == [
        (3.0, 1, "relay"),
        (5.0, 2, "relay"),
        (7.0, 3, "relay"),
    ]
    if back:
        assert (9.0, 0, "relay", 3) in ev0
        # 0 broadcasts at 10; 1 (deaf until 3 + 1 + 7 = 11) hears it at 11 and relays
        # again: two re-entries by the horizon 12.
        assert (11.0, 1, "relay", 0) in events(res.trace, agent=1)
        assert res.summary["reentries"] == 2
        assert res.summary["waves_reentrant"] == 1
    else:
        assert (9.0, 0, "busy", 3) in ev0
        assert res.summary["reentries"] == 0


def test_summary_counts_match_the_wave_table_on_intel_lab():
    """The engine's counts equal the ones read from the trace (lossy measured links)."""
    from wospp_des.topology import load_dataset

    g = load_dataset("intel_lab")
    total = 0
    for seed in (7, 10, 11):
        sim = Simulation(
            g,
            LeaderElection,
            params=Params(t_ref=10, tp_max=100),
            channel=ChannelSpec(delay=1),
            seed=seed,
            trace=True,
        )
        res = sim.run("10 tp_max")
        waves = res.waves()
        assert res.summary["reentries"] == int(waves["reentries"].sum())
        assert res.summary["waves_reentrant"] == int(waves["reentrant"].sum())
        total += res.summary["reentries"]
    assert total > 0  # these seeds are known to lose every candidate to a circulating wave


def test_no_reentry_in_the_papers_model():
    """Undirected, lossless, delay 0, t_ref 5 > 1: the bound holds, nothing re-enters."""
    g = nx.random_geometric_graph(40, 0.3, seed=3)
    res = run(g, t_ref=5, horizon=3000, primitive=SizeEstimation)
    assert res.summary["initiations"] > 10
    assert res.summary["reentries"] == 0


def test_literal_rule_counts_reentry_too():
    # Under the literal rule the ring's circulation is the same (nobody's timer runs).
    res = run(directed_ring(4), t_ref=3, horizon=13, expiry="literal")
    assert res.summary["reentries"] == 9


def _memory_after(horizon: float) -> tuple[int, int]:
    """Traced memory held once a run to ``horizon`` is over, and its initiations."""
    g = nx.random_geometric_graph(30, 0.35, seed=1)
    tracemalloc.start()
    sim = Simulation(
        g, SizeEstimation, params=Params(t_ref=5, tp_max=50), seed=2, sample_every=horizon
    )
    res = sim.run(horizon)
    current, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return current, res.summary["initiations"] + res.summary["relays"]


@pytest.mark.slow
def test_member_sets_of_dead_waves_are_freed():
    """Memory does not grow with the number of waves: dead waves' member sets are freed.

    Keeping one set entry per activation would hold at least 8 bytes per activation
    (a pointer-sized hash slot), several MB for the longer run; what the run holds at
    the end differs by far less between a horizon of 5,000 and one of 40,000.
    """
    short_mem, _ = _memory_after(5_000)
    long_mem, activations = _memory_after(40_000)
    assert activations > 100_000
    assert long_mem - short_mem < 8 * activations / 10
    assert long_mem - short_mem < 200_000


@pytest.mark.parametrize(("t_ref", "back"), [(5, True), (6, False)])
def test_loss_makes_a_ring_circulate_up_to_the_bound_for_any_loss(t_ref, back):
    # Undirected ring of 6 (both directions), the link 0 -> 5 always loses its ping: the
    # wave of 0 goes one way round, 1 .. 5 relay at 2 .. 6 and 5's ping reaches 0 at 7,
    # 6 steps after 0 became active: heard iff 1 + t_ref <= 6. The lossless bound
    # (t_ref > 1) does not cover this; the bound for any loss, 6 * 1 - 1 = 5, does.
    g = nx.cycle_graph(6).to_directed()
    g.edges[0, 5]["p_loss"] = 1.0
    b = reentry_bound(g)
    assert (b["bound"], b["bound_any"], b["lossy"]) == (1.0, 5.0, True)
    res = run(g, t_ref=t_ref, horizon=12)
    assert [e[:2] for e in events(res.trace, event="relay")][:5] == [
        (2.0, 1),
        (3.0, 2),
        (4.0, 3),
        (5.0, 4),
        (6.0, 5),
    ]
    if back:
        assert (7.0, 0, "relay", 5) in events(res.trace, agent=0)
        # then round again: 1 at 8 .. 5 at 12 (deaf until 2 + 1 + 5 = 8 for agent 1)
        assert res.summary["reentries"] == 6
    else:
        assert (7.0, 0, "busy", 5) in events(res.trace, agent=0)
        assert res.summary["reentries"] == 0
