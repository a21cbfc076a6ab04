"""The radio (``[radio]``): airtime, superposition, destruction, capture, half duplex.

Hand-worked graphs: a listener (agent 0, at the origin) and senders with edges into it
only, so nothing but the listener hears. Sender 1 sits at (1, 0) (bearing 0 from the
listener), sender 2 at (0, 1) (bearing pi/2), sender 3 at (-1, 0) (bearing pi). A sender
initiates at its start time and broadcasts ``t_activate = 1`` later; edge delays are 0
unless given, so a ping arrives when it is sent.
"""

from __future__ import annotations

import math
from typing import Any

import networkx as nx
import pytest

from wospp_des.engine.params import Params
from wospp_des.engine.radio import Radio, RadioSpec
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError

from helpers.primitives import OneShot

POS = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (0.0, 1.0), 3: (-1.0, 0.0)}
BEARING = {1: 0.0, 2: math.pi / 2, 3: math.pi}


class Listen(OneShot):
    """:class:`OneShot` whose agents record, at each relay, the time and the bearings."""

    name = "listen"
    needs_direction = True

    def setup(self, agent: Any) -> None:
        agent.mem = []
        super().setup(agent)

    def relay(self, agent: Any, pings: Any) -> None:
        agent.mem.append((agent.now, [p.bearing for p in pings]))


def run(
    starts: dict[int, float],
    radio: dict | None,
    *,
    rssi: dict[int, float | None] | None = None,
    delay: dict[int, float] | None = None,
    t_ref: float = 3,
    horizon: float = 30,
) -> tuple[list, dict]:
    """Run the listener graph; the listener's relays and the summary."""
    g = nx.DiGraph()
    g.add_node(0, pos=POS[0])
    for s in starts:
        if s == 0:
            continue
        g.add_node(s, pos=POS[s])
        attrs: dict[str, float | None] = {}
        if rssi is not None:
            attrs["rssi"] = rssi[s]
        if delay is not None and s in delay:
            attrs["delay"] = delay[s]
        g.add_edge(s, 0, **attrs)
    prim = Listen(start=starts)
    sim = Simulation(
        g,
        prim,
        params=Params(tp_max=100, t_ref=t_ref, t_activate=1),
        radio=None if radio is None else RadioSpec.from_dict(radio, None),
    )
    result = sim.run(horizon)
    return sim.agents[0].mem, result.summary


def counts(summary: dict) -> tuple[int, int, int]:
    return summary["pings_concurrent"], summary["bearings_lost"], summary["pings_destroyed"]


def test_without_a_radio_both_pings_are_heard_with_bearings_and_no_counters():
    heard, summary = run({1: 1, 2: 1}, None)
    assert heard == [(2, [BEARING[1], BEARING[2]])]
    assert "pings_concurrent" not in summary


def test_none_hears_both_and_counts_them_concurrent():
    heard, summary = run({1: 1, 2: 1}, {"collisions": "none"})
    assert heard == [(2, [BEARING[1], BEARING[2]])]
    assert counts(summary) == (2, 0, 0)


def test_superpose_equal_pings_are_one_ping_without_bearing():
    heard, summary = run({1: 1, 2: 1}, {"collisions": "superpose"})
    assert heard == [(2, [None])]
    assert counts(summary) == (2, 1, 0)


@pytest.mark.parametrize("strong", [1, 2])
def test_superpose_captured_by_a_sender_6_db_stronger(strong):
    rssi = {1: -70.0, 2: -70.0}
    rssi[strong] = -64.0
    heard, summary = run({1: 1, 2: 1}, {"collisions": "superpose"}, rssi=rssi)
    assert heard == [(2, [BEARING[strong]])]
    assert counts(summary) == (2, 0, 0)


@pytest.mark.parametrize(("margin", "captured"), [(2.0, False), (2.99, False), (3.0, True)])
def test_capture_needs_the_3_db_margin(margin, captured):
    rssi = {1: -70.0 + margin, 2: -70.0}
    heard, summary = run({1: 1, 2: 1}, {"collisions": "superpose"}, rssi=rssi)
    assert heard == [(2, [BEARING[1] if captured else None])]
    assert summary["bearings_lost"] == (0 if captured else 1)


def test_capture_db_is_the_threshold():
    rssi = {1: -64.0, 2: -70.0}
    heard, _ = run({1: 1, 2: 1}, {"collisions": "superpose", "capture_db": 10}, rssi=rssi)
    assert heard == [(2, [None])]


def test_capture_must_beat_every_other_sender():
    # 1 beats 3 by 6 dB but 2 by 1 dB only: nobody captures
    rssi = {1: -64.0, 2: -65.0, 3: -70.0}
    heard, summary = run({1: 1, 2: 1, 3: 1}, {"collisions": "superpose"}, rssi=rssi)
    assert heard == [(2, [None])]
    assert counts(summary) == (3, 1, 0)


def test_a_link_without_power_makes_the_group_equal():
    heard, _ = run({1: 1, 2: 1}, {"collisions": "superpose"}, rssi={1: -50.0, 2: None})
    assert heard == [(2, [None])]


def test_destroy_equal_pings_are_all_lost():
    heard, summary = run({1: 1, 2: 1}, {"collisions": "destroy"})
    assert heard == []
    assert counts(summary) == (2, 0, 2)


def test_destroy_captured_keeps_only_the_captor():
    rssi = {1: -70.0, 2: -60.0, 3: -75.0}
    heard, summary = run({1: 1, 2: 1, 3: 1}, {"collisions": "destroy"}, rssi=rssi)
    assert heard == [(2, [BEARING[2]])]
    assert counts(summary) == (3, 0, 2)


def test_destroyed_pings_are_lost_events_of_the_trace():
    g = nx.DiGraph()
    for s in (0, 1, 2):
        g.add_node(s, pos=POS[s])
    g.add_edges_from([(1, 0), (2, 0)])
    spec = RadioSpec(airtime=1, collisions="destroy")
    sim = Simulation(
        g,
        Listen(start={1: 1, 2: 1}),
        params=Params(tp_max=100, t_activate=1),
        trace=True,
        radio=spec,
    )
    trace = sim.run(10).trace
    lost = trace[trace.event == "lost"]
    assert lost[["time", "agent"]].values.tolist() == [[3.0, 0], [3.0, 0]]
    assert sorted(lost.sender.tolist()) == [1, 2]
    assert not (trace.event == "hear").any()


def test_a_directional_primitive_counts_a_ping_without_bearing_and_keeps_its_estimate():
    from wospp_des.engine.channel_spec import Ping
    from wospp_des.primitives import primitive_class
    from wospp_des.primitives.swarm_center import DirectionState

    state = DirectionState(1.25)
    state.record(None)
    assert state.n_pings == 1 and state.sx == state.sy == 0.0
    agent = type("A", (), {})()
    agent.mem = DirectionState(1.25)
    prim = primitive_class("localize_object")()
    prim.record_pings(agent, [Ping(None), Ping(None)])
    assert agent.mem.n_pings == 2 and agent.mem.estimate == 1.25
    prim.record_pings(agent, [Ping(None), Ping(0.5)])
    assert agent.mem.n_pings == 4 and agent.mem.estimate == pytest.approx(0.5)


def test_a_lone_ping_is_heard_at_the_end_of_its_airtime():
    heard, summary = run({1: 1}, {"collisions": "destroy", "airtime": 2.5})
    assert heard == [(4.5, [BEARING[1]])]
    assert counts(summary) == (0, 0, 0)


def test_partial_overlap_is_concurrent():
    # arrivals at 2 and 3 with airtime 2: [2, 4) and [3, 5) overlap; heard at 5
    heard, summary = run({1: 1, 2: 2}, {"collisions": "superpose", "airtime": 2})
    assert heard == [(5, [None])]
    assert counts(summary) == (2, 1, 0)
    heard, summary = run({1: 1, 2: 2}, {"collisions": "destroy", "airtime": 2})
    assert heard == []
    assert counts(summary) == (2, 0, 2)


def test_back_to_back_pings_are_not_concurrent():
    # arrivals at 2 and 4 with airtime 2: [2, 4) and [4, 6) do not overlap
    heard, summary = run({1: 1, 2: 3}, {"collisions": "destroy", "airtime": 2}, t_ref=0.5)
    assert heard == [(4, [BEARING[1]]), (6, [BEARING[2]])]
    assert counts(summary) == (0, 0, 0)


def test_a_chain_of_overlaps_is_one_group():
    # [2, 4), [3.5, 5.5), [5, 7): each overlaps the next; one group decided at 7
    heard, summary = run({1: 1, 2: 2.5, 3: 4}, {"collisions": "superpose", "airtime": 2}, t_ref=0.5)
    assert heard == [(7, [None])]
    assert counts(summary) == (3, 1, 0)


def test_none_with_airtime_hears_each_ping_at_its_own_end():
    heard, summary = run({1: 1, 2: 3}, {"airtime": 3}, t_ref=0.5)
    # [2, 5) and [4, 7) overlap: counted, yet each is heard on its own, with its
    # bearing; the listener hears the first at 5, broadcasts at 6, listens from 6.5
    assert heard == [(5, [BEARING[1]]), (7, [BEARING[2]])]
    assert counts(summary) == (2, 0, 0)


def test_edge_delays_set_the_arrivals():
    # both sent at 2; the delay of 1 -> 0 is 1: arrivals 3 and 2, airtime 1.5 -> overlap
    heard, _ = run({1: 1, 2: 1}, {"collisions": "superpose", "airtime": 1.5}, delay={1: 1})
    assert heard == [(4.5, [None])]
    heard, _ = run({1: 1, 2: 1}, {"collisions": "superpose", "airtime": 0.5}, delay={1: 1})
    assert heard == [(2.5, [BEARING[2]])]


@pytest.mark.parametrize(
    ("arrival", "half", "heard_at"),
    [
        (4.0, True, None),  # [4, 8) overlaps the listener's transmission [2, 6)
        (5.5, True, None),
        (4.0, False, 8.0),  # without half duplex the listener (inactive from 3) hears it
        (6.0, True, 10.0),  # [6, 10) starts when the transmission ends
    ],
)
def test_half_duplex(arrival, half, heard_at):
    # the listener initiates at 1, broadcasts at 2 (airtime 4), is refractory until 3
    heard, _ = run(
        {0: 1, 1: arrival - 1},
        {"airtime": 4, "half_duplex": half},
        t_ref=1,
    )
    assert heard == ([] if heard_at is None else [(heard_at, [BEARING[1]])])


def test_half_duplex_at_airtime_zero_is_the_broadcast_instant():
    radio = Radio(RadioSpec(half_duplex=True), None, [None, None], {})
    radio.transmitted(0, 5.0)
    seen: list = []

    class Ear:
        def hear(self, pings, now, ordered):
            seen.append((pings, now))

    radio.agents = [Ear(), Ear()]
    radio.deliver(5.0, [(0, [(1, (1, 0), 0.0, 0.0, None, set())])])
    radio.deliver(6.0, [(0, [(1, (1, 0), 0.0, 0.0, None, set())])])
    assert [now for _, now in seen] == [6.0]


def test_an_all_default_radio_changes_nothing_on_a_random_swarm():
    from wospp_des.primitives import primitive_class
    from wospp_des.topology import build_topology

    g = build_topology({"kind": "random_disc", "n": 40, "radius": 1.5, "seed": 2})
    sync = primitive_class("swarm_center")
    a = Simulation(g, sync, params=Params(tp_max=30), seed=5, trace=True).run(200)
    b = Simulation(g, sync, params=Params(tp_max=30), seed=5, trace=True, radio=RadioSpec()).run(
        200
    )
    assert a.trace.equals(b.trace)
    assert a.metrics.equals(b.metrics)
    assert b.summary["pings_concurrent"] > 0  # swarm-centre waves arrive together
    assert {k: v for k, v in b.summary.items() if k not in ("pings_concurrent",)} == {
        **a.summary,
        "bearings_lost": 0,
        "pings_destroyed": 0,
    }


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"airtime": -1}, "radio.airtime"),
        ({"airtime": math.nan}, "radio.airtime"),
        ({"capture_db": -3}, "radio.capture_db"),
        ({"capture_db": math.nan}, "radio.capture_db"),
        ({"collisions": "collide"}, "radio.collisions"),
        ({"half_duplex": 1}, "radio.half_duplex"),
        ({"airtimes": 1}, "radio.airtimes"),
        ({"airtime_s": 1e-3}, "radio.airtime_s"),  # needs a time unit
        ({"airtime_s": 1e-3, "airtime": 1}, "radio.airtime_s"),
    ],
)
def test_bad_radio_names_the_key(table, key):
    with pytest.raises(ConfigError) as info:
        RadioSpec.from_dict(table, None)
    assert info.value.key == key
    assert key in str(info.value)


def test_airtime_in_seconds_uses_the_time_unit():
    assert RadioSpec.from_dict({"airtime_s": 4e-3}, 1e-3).airtime == pytest.approx(4.0)
