"""Hand-worked traces on tiny graphs: the time of every event is asserted.

Conventions for all cases: t_activate = 1, delay 0 unless stated; the OneShot
primitive (``helpers.primitives``) lets chosen agents initiate once at chosen times and
does nothing else, so each case has exactly one wave whose every step can be worked out
by hand.
"""

from __future__ import annotations

import networkx as nx
import pytest

from wospp_des import Params, Simulation
from wospp_des.engine.kernel import PRIO_TIMER, at
from wospp_des.primitives import LeaderElection
from wospp_des.testing import assert_no_hearing_while_busy, events, run_traced

from helpers.primitives import OneShot


def run(graph, horizon=20, **kw):
    opts = {k: kw.pop(k) for k in ("start", "relay_timer") if k in kw}
    return run_traced(graph, OneShot, horizon, options=opts, **kw)


def test_three_agent_line():
    res = run(nx.path_graph(3), start={0: 3}, t_ref=2)
    assert events(res.trace) == [
        (3.0, 0, "initiate", None),
        (4.0, 0, "broadcast", None),
        (4.0, 1, "hear", 0),
        (4.0, 1, "relay", 0),
        (5.0, 1, "broadcast", None),
        (5.0, 0, "busy", 1),
        (5.0, 2, "hear", 1),
        (5.0, 2, "relay", 1),
        (6.0, 0, "inactive", None),
        (6.0, 2, "broadcast", None),
        (6.0, 1, "busy", 2),
        (7.0, 1, "inactive", None),
        (8.0, 2, "inactive", None),
    ]
    assert (res.trace["wave_initiator"] == 0).all()
    assert (res.trace["wave_start"] == 3.0).all()


def test_triangle_simultaneous_relays_do_not_hear_each_other():
    res = run(nx.complete_graph(3), start={0: 3}, t_ref=2)
    assert events(res.trace) == [
        (3.0, 0, "initiate", None),
        (4.0, 0, "broadcast", None),
        (4.0, 1, "hear", 0),
        (4.0, 1, "relay", 0),
        (4.0, 2, "hear", 0),
        (4.0, 2, "relay", 0),
        (5.0, 1, "broadcast", None),
        (5.0, 0, "busy", 1),
        (5.0, 2, "busy", 1),
        (5.0, 2, "broadcast", None),
        (5.0, 0, "busy", 2),
        (5.0, 1, "busy", 2),
        (6.0, 0, "inactive", None),
        (7.0, 1, "inactive", None),
        (7.0, 2, "inactive", None),
    ]


@pytest.mark.parametrize("p_loss", [0.0, 1.0])
def test_pair_with_certain_and_no_loss(p_loss):
    res = run(nx.path_graph(2), start={0: 3}, t_ref=2, p_loss=p_loss, seed=5)
    head = [(3.0, 0, "initiate", None), (4.0, 0, "broadcast", None)]
    if p_loss == 1.0:
        assert events(res.trace) == [*head, (4.0, 1, "lost", 0), (6.0, 0, "inactive", None)]
    else:
        assert events(res.trace)[:4] == [*head, (4.0, 1, "hear", 0), (4.0, 1, "relay", 0)]
    assert res.summary["pings_lost"] == (1 if p_loss == 1.0 else 0)


def test_pair_with_delay_two():
    res = run(nx.path_graph(2), start={0: 3}, t_ref=6, delay=2)
    assert events(res.trace) == [
        (3.0, 0, "initiate", None),
        (4.0, 0, "broadcast", None),
        (6.0, 1, "hear", 0),
        (6.0, 1, "relay", 0),
        (7.0, 1, "broadcast", None),
        (9.0, 0, "busy", 1),
        (10.0, 0, "inactive", None),
        (13.0, 1, "inactive", None),
    ]


def test_per_edge_delay_on_digraph_and_refractory_ends_before_hearing():
    # 0 -> 1 instant, 1 -> 0 one step: 1's ping reaches 0 exactly when 0's refractory
    # ends (t = 6), and "refractory ends first, then pings are heard" lets 0 hear it.
    g = nx.DiGraph()
    g.add_edge(0, 1, delay=0)
    g.add_edge(1, 0, delay=1)
    res = run(g, horizon=8, start={0: 3}, t_ref=2)
    assert events(res.trace, agent=0) == [
        (3.0, 0, "initiate", None),
        (4.0, 0, "broadcast", None),
        (6.0, 0, "inactive", None),
        (6.0, 0, "hear", 1),
        (6.0, 0, "relay", 1),
        (7.0, 0, "broadcast", None),
    ]


def test_expiry_at_relay_instant_is_deferred_by_default():
    # Agent 1's timer expires at t=4, the instant it relays: Relay runs first; the
    # expiry waits until 1 is inactive again (4 + 1 + t_ref = 7) and it initiates then.
    res = run(nx.path_graph(2), horizon=12, start={0: 3, 1: 4}, t_ref=2)
    assert events(res.trace, agent=1) == [
        (4.0, 1, "hear", 0),
        (4.0, 1, "relay", 0),
        (4.0, 1, "deferred", None),
        (5.0, 1, "broadcast", None),
        (7.0, 1, "inactive", None),
        (7.0, 1, "initiate", None),
        (8.0, 1, "broadcast", None),
        (9.0, 1, "busy", 0),
        (10.0, 1, "inactive", None),
    ]
    # agent 0 (refractory until 6) hears 1's new wave at t=8 and relays it
    assert (8.0, 0, "relay", 1) in events(res.trace, agent=0)


def test_expiry_at_relay_instant_vanishes_if_relay_resets_the_timer():
    res = run(nx.path_graph(2), horizon=12, start={0: 3, 1: 4}, relay_timer=50, t_ref=2)
    kinds = [e for _, _, e, _ in events(res.trace, agent=1)]
    assert "deferred" not in kinds and "initiate" not in kinds
    assert kinds.count("broadcast") == 1


def test_literal_rule_runs_both_blocks_and_broadcasts_once():
    res = run(nx.path_graph(2), horizon=12, start={0: 3, 1: 4}, t_ref=2, expiry="literal")
    assert events(res.trace, agent=1)[:4] == [
        (4.0, 1, "hear", 0),
        (4.0, 1, "relay", 0),
        (4.0, 1, "initiate", None),
        (5.0, 1, "broadcast", None),
    ]
    assert [e for _, _, e, _ in events(res.trace, agent=1)].count("broadcast") == 1


def test_literal_rule_fires_mid_refractory():
    # Agent 1 relays at 4, broadcasts at 5, is refractory until 5 + 4 = 9; its timer
    # expires at 7: literally read, it becomes active and pings again at 8.
    res = run(nx.path_graph(2), horizon=20, start={0: 3, 1: 7}, t_ref=4, expiry="literal")
    ev1 = events(res.trace, agent=1)
    assert (7.0, 1, "initiate", None) in ev1
    assert [t for t, _, e, _ in ev1 if e == "broadcast"] == [5.0, 8.0]
    # the refractory period that was cut short leaves no "inactive" row at 9
    assert [t for t, _, e, _ in ev1 if e == "inactive"] == [12.0]


def test_skip_rule_runs_initiate_silently():
    res = run(nx.path_graph(2), horizon=12, start={0: 3, 1: 7}, t_ref=4, expiry="skip")
    ev1 = events(res.trace, agent=1)
    assert (7.0, 1, "skipped", None) in ev1
    assert [t for t, _, e, _ in ev1 if e == "broadcast"] == [5.0]


def test_no_hearing_while_busy_on_a_busy_swarm(wospp_run, wospp_graph):
    res = wospp_run(wospp_graph("grid", 4), "size_estimation", 400, t_ref=3, tp_max=40, seed=2)
    assert res.summary["relays"] > 100
    assert_no_hearing_while_busy(res.trace)


def test_agent_failing_while_active_never_broadcasts():
    # Agent 1 relays at 4 and would broadcast at 5; it fails at 4.5 and rejoins at 4.8,
    # so the broadcast scheduled before the failure must not go out.
    g = nx.path_graph(3)
    sim = Simulation(
        g, OneShot, params=Params(t_ref=2), options={"start": {0: 3}}, trace=True, sample_every=1
    )
    agent1 = sim.agents[1]
    at(sim.env, 4.5, PRIO_TIMER, lambda _e: agent1.fail())
    at(sim.env, 4.8, PRIO_TIMER, lambda _e: agent1.join())
    res = sim.run(12)
    kinds = [e for _, _, e, _ in events(res.trace, agent=1)]
    assert kinds[:4] == ["hear", "relay", "fail", "join"]
    assert "broadcast" not in kinds
    assert events(res.trace, agent=2) == []  # the wave died with agent 1


def test_failed_candidates_leave_the_leader_count():
    g = nx.complete_graph(4)
    sim = Simulation(g, LeaderElection, params=Params(t_ref=5, tp_max=1000), seed=1)
    for a in sim.agents[:3]:
        at(sim.env, 0.5, PRIO_TIMER, lambda _e, a=a: a.fail())
    res = sim.run(10)
    assert res.summary["candidates_final"] == 1
    assert res.summary["time_to_one_leader"] == 0.5


def test_relay_joins_the_wave_of_the_first_ping_in_sender_order():
    # 0 and 2 initiate at 3; 1 hears both pings at 4 and relays once, for the wave of
    # the first ping in sender order (agent 0's), whatever order the pings came in.
    res = run(nx.path_graph(3), start={0: 3, 2: 3}, t_ref=2)
    assert events(res.trace, agent=1)[:3] == [
        (4.0, 1, "hear", 0),
        (4.0, 1, "hear", 2),
        (4.0, 1, "relay", 0),
    ]
    mine = res.trace[(res.trace["agent"] == 1) & res.trace["event"].isin(["relay", "broadcast"])]
    assert (mine["wave_initiator"] == 0).all() and (mine["wave_start"] == 3.0).all()
