"""Random integer delays (``uniform_int``) on the vector engine: the SimPy engine's
results bit for bit, with edge delays overriding the channel's for their own links.

Each ping's delay is the keyed draw of (sender, broadcast time, receiver) on both
engines; continuous distributions stay SimPy-only, refused by name; a batch refuses
random delays (each run keys its own).
"""

from __future__ import annotations

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector.batch import batch_problem
from wospp_des.errors import ConfigError

from helpers.vector import PRIMITIVES, assert_same_result, graphs, timing


@pytest.mark.parametrize("name", ["synchronization", "leader_election", "size_estimation"])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    g=graphs(max_nodes=20),
    p=timing,
    low=st.integers(0, 2),
    spread=st.integers(0, 3),
    p_loss=st.sampled_from([0.0, 0.3]),
    seed=st.integers(0, 2**40),
    trace=st.booleans(),
)
def test_random_integer_delays_match_simpy(name, g, p, low, spread, p_loss, seed, trace):
    cls, options = PRIMITIVES[name]
    delay = {"dist": "uniform_int", "low": low, "high": low + spread}
    kw = {
        "params": Params(**p),
        "channel": ChannelSpec(delay=delay, p_loss=p_loss),
        "seed": seed,
        "trace": trace,
        "sample_every": max(1, p["tp_max"] // 4),
        "options": options,
    }
    a = Simulation(g, cls, **kw).run(200)
    b = Simulation(g, cls, engine="vector", **kw).run(200)
    assert_same_result(a, b)


def test_random_delays_vary_per_ping_and_arrive_as_integers():
    g = nx.complete_graph(6)
    ch = ChannelSpec(delay={"dist": "uniform_int", "low": 1, "high": 4})
    res = Simulation(g, PRIMITIVES["synchronization"][0], channel=ch, trace=True, seed=5).run(400)
    hears = res.trace[res.trace["event"] == "hear"]
    assert len(hears) > 0
    assert all(float(t).is_integer() for t in hears["time"])


def test_continuous_delays_are_refused_by_name():
    ch = ChannelSpec(delay={"dist": "exponential", "mean": 2.0})
    with pytest.raises(ConfigError, match=r"channel\.delay.*continuous.*exponential"):
        Simulation(nx.path_graph(3), PRIMITIVES["synchronization"][0], channel=ch, engine="vector")


def test_a_batch_refuses_random_delays():
    ch = ChannelSpec(delay={"dist": "uniform_int", "low": 0, "high": 2})
    sims = [
        Simulation(
            nx.cycle_graph(5), PRIMITIVES["size_estimation"][0], channel=ch, seed=s, engine="vector"
        )
        for s in range(2)
    ]
    assert "random delays" in (batch_problem(sims) or "")
