"""Direction of arrival, delay distributions, and invalid input raising ConfigError."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

import wospp_des as w
from wospp_des import ChannelSpec, ConfigError, Params, Simulation
from wospp_des.engine.primitive import Primitive
from wospp_des.primitives import SizeEstimation, Synchronization
from wospp_des.testing import events, run_traced

from helpers.primitives import OneShot


class RecordBearings(Primitive):
    """Agent 0 initiates every 10 steps; everyone records the bearings it hears."""

    name = "record_bearings"
    needs_direction = True

    def setup(self, agent):
        agent.mem = []
        if agent.index == 0:
            agent.set_timer(1)
        else:
            agent.deactivate_timer()

    def initiate(self, agent):
        agent.set_timer(10)

    def relay(self, agent, pings):
        agent.mem.extend(p.bearing for p in pings)


def _pair(x1=1.0, y1=0.0):
    g = nx.Graph()
    g.add_node(0, pos=(0.0, 0.0))
    g.add_node(1, pos=(x1, y1))
    g.add_edge(0, 1)
    return g


def _bearings(g, horizon=200, **channel):
    sim = Simulation(
        g, RecordBearings, params=Params(t_ref=3, tp_max=10), channel=ChannelSpec(**channel), seed=4
    )
    sim.run(horizon)
    return sim.agents[1].mem


def test_bearing_points_from_receiver_to_sender():
    assert _bearings(_pair(1.0, 0.0))[0] == pytest.approx(math.pi)
    assert _bearings(_pair(0.0, 2.0))[0] == pytest.approx(-math.pi / 2)


def test_bearing_quantised_to_sectors():
    b = _bearings(_pair(1.0, 0.9), sectors=4)  # true bearing about -138 degrees
    # the nearest sector centre to -138 degrees is -180 (== 180) degrees
    assert abs(math.remainder(b[0] - math.pi, 2 * math.pi)) < 1e-9
    assert all(abs(x / (math.pi / 2) - round(x / (math.pi / 2))) < 1e-9 for x in b)


def test_bearing_noise_has_the_requested_spread():
    b = np.array(_bearings(_pair(1.0, 0.0), horizon=3000, noise=0.2))
    err = np.angle(np.exp(1j * (b - math.pi)))
    assert len(b) > 200
    assert abs(err.mean()) < 0.04 and 0.16 < err.std() < 0.24


def test_directional_primitive_needs_positions():
    with pytest.raises(ConfigError, match="positions"):
        Simulation(nx.path_graph(3), RecordBearings)


def test_uniform_int_delay_within_range_and_keyed():
    g = nx.path_graph(2)
    a = run_traced(
        g,
        RecordBearingsFree,
        400,
        t_ref=30,
        tp_max=50,
        delay={"dist": "uniform_int", "low": 1, "high": 3},
        seed=2,
    )
    b = run_traced(
        g,
        RecordBearingsFree,
        400,
        t_ref=30,
        tp_max=50,
        delay={"dist": "uniform_int", "low": 1, "high": 3},
        seed=2,
    )
    tr = a.trace
    bc = tr[(tr["event"] == "broadcast") & (tr["agent"] == 0)]["time"].to_numpy()
    hear = tr[(tr["event"] == "hear") & (tr["agent"] == 1)]["time"].to_numpy()
    # each hear belongs to the latest broadcast of agent 0 before it
    d = hear - bc[np.searchsorted(bc, hear, side="right") - 1]
    assert set(d.tolist()) <= {1.0, 2.0, 3.0} and len(set(d.tolist())) > 1
    assert a.trace.equals(b.trace)


class RecordBearingsFree(RecordBearings):
    """The same without direction, on a graph without positions."""

    name = "record_free"
    needs_direction = False


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_ref": -1}, r"params\.t_ref must be >= 0, got -1"),
        ({"tp_max": 0}, r"params\.tp_max must be >= 1, got 0"),
        ({"tp_max": 2.5}, r"params\.tp_max must be an integer, got 2\.5"),
        ({"t_activate": 0}, r"params\.t_activate must be > 0, got 0"),
        ({"expiry": "later"}, r"params\.expiry must be one of defer, literal, skip, got 'later'"),
    ],
)
def test_bad_params(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Params(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"p_loss": 1.5}, r"channel\.p_loss must be a probability in \[0, 1\], got 1\.5"),
        ({"p_loss": -0.1}, r"channel\.p_loss"),
        ({"delay": -2}, r"channel\.delay must be >= 0, got -2"),
        ({"delay": {"dist": "gauss"}}, r"channel\.delay\.dist must be one of"),
        ({"delay": {"dist": "uniform", "low": 3, "high": 1}}, r"channel\.delay\.high"),
        ({"sectors": -4}, r"channel\.sectors"),
        ({"noise": -1.0}, r"channel\.noise"),
    ],
)
def test_bad_channel(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ChannelSpec(**kwargs)


def test_unknown_primitive_and_option():
    with pytest.raises(
        ConfigError, match=r"unknown primitive 'synchronisation'.*did you mean 'synchronization'"
    ):
        w.simulate("synchronisation", n=5, radius=1.0)
    with pytest.raises(ConfigError, match=r"no option 'skip_frst'.*did you mean 'skip_first'"):
        w.simulate("size_estimation", n=5, radius=1.0, skip_frst=True)


def test_bad_horizon_and_graph():
    with pytest.raises(ConfigError, match="horizon"):
        w.simulate("synchronization", n=5, radius=1.0, horizon="ten tp_max")
    with pytest.raises(ConfigError, match="no nodes"):
        Simulation(nx.Graph(), Synchronization)


def test_edge_p_loss_attribute_applies_per_link():
    g = nx.path_graph(3)
    g.edges[0, 1]["p_loss"] = 1.0  # 0 and 1 never hear each other
    res = w.Simulation(g, SizeEstimation, params=Params(t_ref=2, tp_max=20), seed=1).run(400)
    assert res.summary["pings_lost"] > 0
    g.edges[0, 1]["p_loss"] = 2.0
    with pytest.raises(ConfigError, match="p_loss"):
        w.Simulation(g, SizeEstimation)


def test_directed_link_loss_applies_to_its_own_direction():
    # 0 -> 1 always loses, 1 -> 0 never: 0's wave dies at the link, 1's reaches 0.
    g = nx.DiGraph()
    g.add_edge(0, 1, p_loss=1.0)
    g.add_edge(1, 0, p_loss=0.0)
    res = run_traced(g, OneShot, 20, options={"start": {0: 3, 1: 10}}, t_ref=2, seed=3)
    ev = [(t, a, e) for t, a, e, _ in events(res.trace)]
    assert (4.0, 1, "lost") in ev and (4.0, 1, "hear") not in ev
    assert (11.0, 0, "hear") in ev and (11.0, 0, "lost") not in ev


@pytest.mark.parametrize(
    ("rule", "expected"),
    [("combine", 1 - 0.5 * 0.6), ("override", 0.5), ("ignore", 0.4)],
)
def test_edge_loss_rules_set_the_loss_of_a_measured_link(rule, expected):
    """An edge's p_loss = 0.5 meets a global p_loss = 0.4 by the chosen rule."""
    g = nx.complete_graph(6)
    nx.set_edge_attributes(g, 0.5, "p_loss")
    res = Simulation(
        g,
        SizeEstimation,
        params=Params(t_ref=2, tp_max=10),
        channel=ChannelSpec(p_loss=0.4, edge_loss=rule),
        seed=4,
    ).run(4000)
    frac = res.summary["pings_lost"] / res.summary["pings_sent"]
    assert abs(frac - expected) < 0.02, (rule, frac)


def test_edge_loss_rule_is_validated():
    with pytest.raises(ConfigError, match=r"channel.edge_loss must be one of"):
        ChannelSpec(edge_loss="add")


class RecordBearingsTable(RecordBearings):
    """:class:`RecordBearings` reporting each agent's first heard bearing in its table."""

    name = "record_bearings_table"

    def agent_table(self, sim):
        return {"first_bearing": [a.mem[0] if a.mem else math.nan for a in sim.agents]}


def test_wospp_run_takes_every_channel_field(wospp_run):
    # Every field of ChannelSpec goes to the channel, none to Simulation (which would
    # raise TypeError): the measured edge loss of 1 silences the link unless edge_loss
    # says to ignore it, and sectors=4 quantises the bearing to a multiple of 90 degrees.
    g = _pair(1.0, 0.9)  # true bearing from 1 to 0 about -138 degrees
    g.edges[0, 1]["p_loss"] = 1.0
    common = {"t_ref": 3, "tp_max": 10, "sectors": 4}
    silenced = wospp_run(g, RecordBearingsTable, 100, edge_loss="combine", **common)
    heard = wospp_run(g, RecordBearingsTable, 100, edge_loss="ignore", **common)
    assert not (silenced.trace["event"] == "hear").any()
    assert (heard.trace["event"] == "hear").any()
    bearing = heard.agents["first_bearing"].iloc[1]
    assert abs(math.remainder(bearing - math.pi, 2 * math.pi)) < 1e-9  # the sector of 180
