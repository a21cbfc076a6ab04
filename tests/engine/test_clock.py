"""Local clocks: drift, the drift's random walk, jitter and tick, checked by hand.

An isolated agent running synchronization re-arms its timer to ``tp_max`` at every
initiation, so its initiations are one local period apart: ``tp_max / (1 + d·1e-6)``
global units for a drift of d ppm.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.clock import MAX_PPM, Clocks, ClockSpec
from wospp_des.engine.params import Params
from wospp_des.engine.rng import Keys
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError
from wospp_des.primitives import primitive_class

from helpers.primitives import OneShot
from helpers.vector import assert_same_result

SYNC = primitive_class("synchronization")


def lone_agent(clock: dict, *, tp_max: int = 1000, horizon: float = 20_000, seed: int = 3):
    graph = nx.Graph()
    graph.add_node(0)
    params = Params(tp_max=tp_max, t_ref=5, t_activate=2)
    sim = Simulation(
        graph, SYNC, params=params, seed=seed, trace=True, clock=ClockSpec.from_dict(clock)
    )
    trace = sim.run(horizon).trace
    return {e: trace.loc[trace.event == e, "time"].to_numpy() for e in trace.event.unique()}


@pytest.mark.parametrize("ppm", [-40.0, 0.0, 10.0, 20.0, 100_000.0, -100_000.0])
def test_free_running_period_is_tp_max_over_rate(ppm):
    times = lone_agent({"drift_ppm": ppm})
    rate = 1 + ppm * 1e-6
    periods = np.diff(times["initiate"])
    assert len(periods) >= 15
    np.testing.assert_allclose(periods, 1000 / rate, rtol=1e-12)
    # t_activate (2) and t_ref (5) are local durations too
    np.testing.assert_allclose(times["broadcast"] - times["initiate"], 2 / rate, rtol=1e-9)
    np.testing.assert_allclose(times["inactive"] - times["broadcast"], 5 / rate, rtol=1e-9)


def test_zero_drift_period_is_exact():
    times = lone_agent({"drift_ppm": 0})
    assert set(np.diff(times["initiate"]).tolist()) == {1000.0}


def test_drift_distributions_are_keyed_per_agent():
    keys = Keys(11)
    spec = ClockSpec.from_dict({"drift_ppm": {"dist": "normal", "sd": 20}})
    a = Clocks(spec, keys.clock, 4000).start_ppm
    b = Clocks(spec, Keys(11).clock, 4000).start_ppm
    c = Clocks(spec, Keys(12).clock, 4000).start_ppm
    assert a == b and a != c
    assert np.mean(a) == pytest.approx(0, abs=4 * 20 / math.sqrt(4000))
    assert np.std(a) == pytest.approx(20, rel=4 / math.sqrt(2 * 4000))
    # an agent's drift depends on its index, not on how many agents there are
    assert Clocks(spec, keys.clock, 10).start_ppm == a[:10]
    uni = Clocks(
        ClockSpec.from_dict({"drift_ppm": {"dist": "uniform", "low": -40, "high": 40}}),
        keys.clock,
        4000,
    )
    assert min(uni.start_ppm) >= -40 and max(uni.start_ppm) <= 40
    assert np.var(uni.start_ppm) == pytest.approx(80**2 / 12, rel=0.1)


def test_simulation_reports_starting_drift():
    graph = nx.path_graph(5)
    spec = ClockSpec.from_dict({"drift_ppm": {"dist": "uniform", "low": -40, "high": 40}})
    sim = Simulation(graph, SYNC, params=Params(tp_max=100), seed=5, clock=spec)
    table = sim.run(500).agents
    assert table["drift_ppm"].tolist() == Clocks(spec, Keys(5).clock, 5).start_ppm


def test_random_walk_stays_within_its_bound():
    spec = ClockSpec.from_dict({"drift_ppm": 2, "walk_ppm": 2, "walk_every": 10, "max_ppm": 3})
    clocks = Clocks(spec, Keys(1).clock, 50)
    path = np.array([clocks.drift_path(i, 399) for i in range(50)])
    assert clocks.drift_at(7, 10 * 399 + 5) == path[7, -1]
    assert np.abs(path).max() <= 3
    assert (np.abs(path) == 3).mean() > 0.05  # it does reach the bound
    assert np.unique(path[:, 1:] - path[:, :-1]).size > 100  # and it walks


def test_random_walk_increments_have_variance_walk_squared_over_three():
    walk = 5.0
    spec = ClockSpec.from_dict(
        {"drift_ppm": 0, "walk_ppm": walk, "walk_every": 7, "max_ppm": MAX_PPM}
    )
    clocks = Clocks(spec, Keys(2).clock, 100)
    path = np.array([clocks.drift_path(i, 200) for i in range(100)])
    steps = np.diff(path, axis=1).ravel()
    n = steps.size
    var = walk**2 / 3
    # standard error of a variance estimate of uniform steps: sqrt(m4 - var^2) / sqrt(n)
    se = math.sqrt(walk**4 / 5 - var**2) / math.sqrt(n)
    assert abs(steps.var() - var) < 4 * se
    assert abs(steps.mean()) < 4 * math.sqrt(var / n)
    assert np.abs(steps).max() <= walk


def test_a_timer_across_walk_steps_by_hand():
    spec = ClockSpec.from_dict(
        {"drift_ppm": 0, "walk_ppm": 50_000, "walk_every": 10, "max_ppm": 90_000}
    )
    clocks = Clocks(spec, Keys(4).clock, 1)
    d1 = clocks.drift_at(0, 10)
    d2 = clocks.drift_at(0, 20)
    assert d1 != 0 and d2 != d1
    # 15 local units from 0: 10 at rate 1, then 5 at rate 1 + d1·1e-6 (if that ends by 20)
    r1 = 1 + d1 * 1e-6
    assert clocks.expiry(0, 0.0, 0.0, 15) == pytest.approx(10 + 5 / r1, rel=1e-12)
    # 25 local units from 0: 10, then 10·r1, then the rest at rate r2
    r2 = 1 + d2 * 1e-6
    assert clocks.expiry(0, 0.0, 0.0, 25) == pytest.approx(20 + (15 - 10 * r1) / r2, rel=1e-12)
    # local time read back later agrees
    assert clocks.local(0, 25.0) == pytest.approx(10 + 10 * r1 + 5 * r2, rel=1e-12)


def test_walking_clock_drives_the_period():
    times = lone_agent(
        {"drift_ppm": 0, "walk_ppm": 20_000, "walk_every": 250, "max_ppm": 60_000}, horizon=30_000
    )
    periods = np.diff(times["initiate"])
    assert np.unique(np.round(periods, 9)).size > 5  # the period changes with the drift
    assert (periods > 1000 / 1.06 - 1e-9).all() and (periods < 1000 / 0.94 + 1e-9).all()


def test_jitter_within_bounds_and_roughly_uniform():
    jitter = 0.5
    delays = []
    for seed in range(10):
        times = lone_agent({"drift_ppm": 0, "jitter": jitter}, tp_max=20, horizon=4000, seed=seed)
        n = min(len(times["initiate"]), len(times["broadcast"]))
        delays.append(times["broadcast"][:n] - times["initiate"][:n] - 2)
    d = np.concatenate(delays)
    assert d.size > 1000
    assert d.min() >= -1e-9 and d.max() <= jitter + 1e-9
    assert d.mean() == pytest.approx(jitter / 2, abs=4 * jitter / math.sqrt(12 * d.size))
    # each fifth of [0, jitter] holds about a fifth of the delays
    counts = np.histogram(d, bins=5, range=(0, jitter))[0] / d.size
    assert np.abs(counts - 0.2).max() < 4 * math.sqrt(0.2 * 0.8 / d.size)


def test_jitter_is_the_keyed_draw_of_the_agent_and_its_broadcast_number():
    # the n-th broadcast of agent i waits jitter * uniform(key, i, 2, n) (the keys the
    # module documents), whichever shortcut computes it
    jitter, seed = 0.5, 4
    times = lone_agent({"drift_ppm": 0, "jitter": jitter}, tp_max=20, horizon=400, seed=seed)
    n = min(len(times["initiate"]), len(times["broadcast"]))
    assert n > 10
    key = Keys(seed).clock
    want = [jitter * keyed.uniform(key, 0, 2, k) for k in range(n)]
    got = times["broadcast"][:n] - (times["initiate"][:n] + 2)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_uniform_next_continues_a_mixed_key():
    for key, a, n in [(0, 0, 0), (12345, 7, 3), (2**64 - 1, 2**40, 2**63)]:
        assert keyed.uniform_next(keyed.mix(key, a, 2), n) == keyed.uniform(key, a, 2, n)


def test_tick_rounds_expiries_up_by_hand():
    graph = nx.path_graph(["a", "b"])
    params = Params(t_ref=3, t_activate=1, tp_max=20)
    spec = ClockSpec.from_dict({"tick": 0.3})
    sim = Simulation(
        graph, OneShot, params=params, options={"start": {"a": 1}}, trace=True, clock=spec
    )
    t = sim.run(10).trace
    got = {(r.agent, r.event): r.time for r in t.itertuples()}
    # timer 1 -> tick 4 (1.2); broadcast at 1.2 + 1 = 2.2 -> 2.4; refractory 2.4 + 3 = 5.4
    assert got["a", "initiate"] == pytest.approx(1.2)
    assert got["a", "broadcast"] == pytest.approx(2.4)
    assert got["a", "inactive"] == pytest.approx(5.4)  # on a tick: not pushed to 5.7
    # b hears at 2.4, broadcasts at 3.4 -> 3.6, refractory to 6.6
    assert got["b", "broadcast"] == pytest.approx(3.6)
    assert got["b", "inactive"] == pytest.approx(6.6)


def test_tick_is_in_local_units():
    graph = nx.Graph()
    graph.add_node("a")
    params = Params(t_ref=3, t_activate=1, tp_max=20)
    spec = ClockSpec.from_dict({"tick": 0.5, "drift_ppm": 100_000})  # local runs 1.1x fast
    sim = Simulation(
        graph, OneShot, params=params, options={"start": {"a": 1.2}}, trace=True, clock=spec
    )
    t = sim.run(10).trace
    got = dict(zip(t.event, t.time, strict=True))
    assert got["initiate"] == pytest.approx(1.5 / 1.1)  # local 1.2 -> tick 1.5
    assert got["broadcast"] == pytest.approx(2.5 / 1.1)  # local 2.5, on a tick
    assert got["inactive"] == pytest.approx(5.5 / 1.1)


@pytest.mark.parametrize("name", ["synchronization", "size_estimation", "leader_election"])
def test_an_ideal_clock_changes_nothing(name):
    graph = nx.random_geometric_graph(25, 0.4, seed=2)
    channel = ChannelSpec(p_loss=0.2, delay=1)
    kwargs = {"params": Params(t_ref=5, tp_max=60), "channel": channel, "seed": 9, "trace": True}
    cls = primitive_class(name)
    plain = Simulation(graph, cls, **kwargs).run(1200)
    ideal = Simulation(graph, cls, clock=ClockSpec.from_dict({"drift_ppm": 0}), **kwargs).run(1200)
    assert ideal.agents.pop("drift_ppm").eq(0).all()
    assert_same_result(plain, ideal)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"drift_ppm": 100_001}, "clock.drift_ppm"),
        ({"drift_ppm": math.nan}, "clock.drift_ppm"),
        ({"drift_ppm": -math.inf}, "clock.drift_ppm"),
        ({"drift_ppm": True}, "clock.drift_ppm"),
        ({"drift_ppm": {"dist": "gauss", "sd": 1}}, "clock.drift_ppm.dist"),
        ({"drift_ppm": {"dist": "normal", "sd": -1}}, "clock.drift_ppm.sd"),
        ({"drift_ppm": {"dist": "normal"}}, "clock.drift_ppm.sd"),
        ({"drift_ppm": {"dist": "uniform", "low": 5, "high": 1}}, "clock.drift_ppm.high"),
        ({"drift_ppm": {"dist": "uniform", "low": -1, "high": 1, "sd": 2}}, "clock.drift_ppm.sd"),
        ({"jitter": -0.1}, "clock.jitter"),
        ({"jitter": math.nan}, "clock.jitter"),
        ({"tick": -1}, "clock.tick"),
        ({"tick": math.inf}, "clock.tick"),
        ({"walk_ppm": 1, "max_ppm": 5}, "clock.walk_every"),
        ({"walk_ppm": 1, "walk_every": 5}, "clock.max_ppm"),
        ({"walk_ppm": 1, "walk_every": 0, "max_ppm": 5}, "clock.walk_every"),
        ({"walk_ppm": -1}, "clock.walk_ppm"),
        ({"walk_ppm": 1, "walk_every": 1, "max_ppm": 1e6}, "clock.max_ppm"),
        ({"drift": 1}, "clock.drift"),
    ],
)
def test_bad_clock_input_names_the_key(table, key):
    with pytest.raises(ConfigError) as info:
        ClockSpec.from_dict(table)
    assert info.value.key == key
    assert key in str(info.value)


def test_an_ideal_clock_changes_nothing_under_faults():
    from wospp_des.engine.faults import apply_faults

    graph = nx.random_geometric_graph(30, 0.35, seed=6)
    faults = {"fail_rate": 2e-3, "join_rate": 5e-3}
    results = []
    for clock in (None, ClockSpec.from_dict({"drift_ppm": 0, "jitter": 0, "tick": 0})):
        sim = Simulation(
            graph, SYNC, params=Params(t_ref=5, tp_max=50), seed=4, trace=True, clock=clock
        )
        apply_faults(sim, faults)
        results.append(sim.run(1500))
    results[1].agents.pop("drift_ppm")
    assert (results[0].trace.event == "fail").sum() > 5
    assert_same_result(*results)


@pytest.mark.parametrize("name", ["synchronization", "size_estimation", "leader_election"])
def test_drifting_runs_send_every_broadcast(name):
    """Times off the integer grid are filed where the kernel runs them: nothing is lost."""
    n = 120
    graph = nx.random_geometric_graph(n, 0.16, seed=3)
    spec = ClockSpec.from_dict(
        {"drift_ppm": {"dist": "normal", "sd": 20}, "jitter": 0.5, "tick": 0.030517578125}
    )
    sim = Simulation(
        graph, primitive_class(name), params=Params(t_ref=5, tp_max=200), seed=3, clock=spec
    )
    s = sim.run(3000).summary
    assert s["broadcasts"] > 2 * n
    # every activation broadcasts, but those still pending at the horizon (one per agent at most)
    assert 0 <= s["initiations"] + s["relays"] - s["broadcasts"] <= n
