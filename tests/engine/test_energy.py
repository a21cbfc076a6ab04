"""Energy accounting: state times x currents, worked by hand on tiny graphs.

The path a - b - c with ``t_activate = 1``, ``t_ref = 3``, delay 0 and one initiator
``a`` (timer at 5): a broadcasts at 6 (refractory 6..9), b hears it and broadcasts at 7
(7..10), c hears b and broadcasts at 8 (8..11); a and b are refractory when the later
pings reach them. At horizon 10, c's refractory period is cut to 8..10.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from wospp_des.engine.energy import EnergyCounts, EnergySpec, account, add_energy, start_counting
from wospp_des.engine.faults import apply_faults
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError

from helpers.primitives import OneShotViews as OneShot

PARAMS = Params(t_ref=3, t_activate=1, tp_max=20)
SPEC = EnergySpec(tx_ma=10.0, rx_ma=20.0, sleep_ma=1.0, voltage=2.0, ping_s=0.0005)
UNIT = 1e-3  # one step is 1 ms


def path3() -> nx.Graph:
    return nx.path_graph(["a", "b", "c"])


def run(engine: str, spec: EnergySpec, horizon: float = 10, faults: dict | None = None):
    sim = Simulation(
        path3(), OneShot, params=PARAMS, options={"start": {"a": 5}}, seed=1, engine=engine
    )
    if faults:
        apply_faults(sim, faults)
    start_counting(sim)
    result = sim.run(horizon)
    return add_energy(result, sim, spec, UNIT)


def energy(tx_s: float, listen_s: float, sleep_s: float, spec: EnergySpec = SPEC) -> float:
    return (
        spec.voltage * (spec.tx_ma * tx_s + spec.rx_ma * listen_s + spec.sleep_ma * sleep_s) / 1e3
    )


@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_path_of_three_listening_only(engine):
    table = run(engine, SPEC).agents.set_index("agent")
    # one broadcast each, 10 ms alive, no sleep: listen 10 ms - 0.5 ms
    assert table["tx_s"].tolist() == pytest.approx([0.0005] * 3, abs=1e-15)
    assert table["sleep_s"].tolist() == [0.0, 0.0, 0.0]
    assert table["listen_s"].tolist() == pytest.approx([0.0095] * 3)
    assert table["energy_j"].tolist() == pytest.approx([energy(0.0005, 0.0095, 0.0)] * 3)


@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_path_of_three_sleeping_while_refractory(engine):
    spec = EnergySpec(**{**SPEC.__dict__, "sleep_refractory": True})
    result = run(engine, spec)
    table = result.agents.set_index("agent")
    # refractory 3, 3 and 2 (cut by the horizon) ms, less the 0.5 ms on the air
    assert table["sleep_s"].tolist() == pytest.approx([0.0025, 0.0025, 0.0015])
    assert table["listen_s"].tolist() == pytest.approx([0.007, 0.007, 0.008])
    expected = [energy(0.0005, 0.007, 0.0025)] * 2 + [energy(0.0005, 0.008, 0.0015)]
    assert table["energy_j"].tolist() == pytest.approx(expected)
    assert result.summary["energy_j_total"] == pytest.approx(sum(expected))
    assert result.summary["energy_j_max"] == pytest.approx(max(expected))
    assert result.summary["energy_j_mean"] == pytest.approx(sum(expected) / 3)


def test_both_engines_agree():
    spec = EnergySpec(**{**SPEC.__dict__, "sleep_refractory": True})
    graph = nx.random_geometric_graph(30, 0.35, seed=4)
    from wospp_des.primitives import primitive_class

    sync = primitive_class("synchronization")
    tables = []
    for engine in ("simpy", "vector"):
        sim = Simulation(graph, sync, params=Params(t_ref=5, tp_max=50), seed=7, engine=engine)
        start_counting(sim)
        res = add_energy(sim.run(1003), sim, spec, UNIT)
        tables.append(res.agents[["energy_j", "tx_s", "listen_s", "sleep_s"]].to_numpy())
    assert tables[0][:, 1].sum() > 0  # agents did broadcast
    np.testing.assert_array_equal(tables[0], tables[1])


def test_failed_and_absent_agents_spend_nothing_while_out():
    spec = EnergySpec(**{**SPEC.__dict__, "sleep_refractory": True})
    faults = {
        "fail_at": {"time": 9, "agents": ["c"]},  # c fails 1 step into its refractory
        "absent": {"agents": ["b"]},  # b is out until 7: a's ping at 6 is not heard
        "join_at": {"time": 7, "agents": ["b"]},
    }
    table = run("simpy", spec, faults=faults).agents.set_index("agent")
    # a: broadcasts at 6, refractory 6..9; b joins at 7 and hears nothing (no one
    # sends after 6); c hears nothing either, so only a broadcasts.
    assert table.loc["a", "tx_s"] == pytest.approx(0.0005)
    assert table.loc["b", "tx_s"] == 0.0 and table.loc["c", "tx_s"] == 0.0
    assert table.loc["b", "listen_s"] == pytest.approx(0.003)  # alive 7..10
    assert table.loc["c", "listen_s"] == pytest.approx(0.009)  # alive 0..9
    assert table.loc["a", "sleep_s"] == pytest.approx(0.0025)


def test_failure_cuts_the_refractory_period():
    spec = EnergySpec(**{**SPEC.__dict__, "sleep_refractory": True})
    faults = {"fail_at": {"time": 9, "agents": ["c"]}}  # c broadcast at 8 (refractory 8..11)
    table = run("simpy", spec, horizon=12, faults=faults).agents.set_index("agent")
    assert table.loc["c", "sleep_s"] == pytest.approx(0.0005)  # 1 ms refractory - 0.5 ms
    assert table.loc["c", "listen_s"] == pytest.approx(0.008)  # alive 9 ms in all
    assert table.loc["a", "sleep_s"] == pytest.approx(0.0025)
    assert table.loc["a", "listen_s"] == pytest.approx(0.009)  # alive 12 ms in all


def test_account_is_state_times_currents():
    counts = EnergyCounts(
        broadcasts=np.array([0, 2]), refractory=np.array([0.0, 8.0]), alive=np.array([5.0, 10.0])
    )
    spec = EnergySpec(
        tx_ma=1.0, rx_ma=2.0, sleep_ma=0.5, voltage=3.0, ping_s=0.25, sleep_refractory=True
    )
    out = account(spec, counts, 1.0)
    assert out["tx_s"].tolist() == [0.0, 0.5]
    assert out["sleep_s"].tolist() == [0.0, 7.5]
    assert out["listen_s"].tolist() == [5.0, 2.0]
    assert out["energy_j"].tolist() == pytest.approx(
        [3.0 * 10.0 / 1e3, 3.0 * (0.5 + 4.0 + 3.75) / 1e3]
    )


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"profile": "cc9999", "ping_s": 1e-3}, "energy.profile"),
        ({"profile": "cc2420", "ping_s": -1e-3}, "energy.ping_s"),
        ({"profile": "cc2420", "ping_s": 1e-3, "tx_ma": -1}, "energy.tx_ma"),
        ({"profile": "cc2420", "ping_s": 1e-3, "rx_ma": math.nan}, "energy.rx_ma"),
        ({"profile": "cc2420", "ping_s": 1e-3, "sleep_ma": math.inf}, "energy.sleep_ma"),
        ({"profile": "cc2420", "ping_s": 1e-3, "voltage": 0}, "energy.voltage"),
        ({"profile": "cc2420", "ping_s": 1e-3, "sleep_refractory": 1}, "energy.sleep_refractory"),
        ({"profile": "cc2420", "ping_s": 1e-3, "tx_mA": 1}, "energy.tx_mA"),
        ({"tx_ma": 1, "rx_ma": 1, "sleep_ma": 0, "ping_s": 1e-3}, "energy.voltage"),
        ({"profile": "cc2420"}, "energy.ping_s"),
    ],
)
def test_bad_energy_input_names_the_key(table, key):
    with pytest.raises(ConfigError) as info:
        EnergySpec.from_dict(table, 1e-3)
    assert info.value.key == key
    assert key in str(info.value)


def test_energy_needs_a_time_unit():
    with pytest.raises(ConfigError, match=r"set experiment\.time_unit") as info:
        EnergySpec.from_dict({"profile": "cc2420", "ping_s": 1e-3}, None)
    assert info.value.key == "energy.ping_s"


def test_cc2420_profile():
    spec = EnergySpec.from_dict({"profile": "cc2420", "ping_s": 1e-3, "rx_ma": 20}, 1e-3)
    assert (spec.tx_ma, spec.rx_ma) == (17.4, 20.0)


def test_refractory_time_follows_the_local_clock():
    from wospp_des.engine.clock import ClockSpec

    spec = EnergySpec(**{**SPEC.__dict__, "sleep_refractory": True})
    graph = nx.Graph()
    graph.add_node("a")
    sim = Simulation(
        graph,
        OneShot,
        params=PARAMS,
        options={"start": {"a": 1}},
        clock=ClockSpec.from_dict({"drift_ppm": 100_000}),  # local time runs 1.1x fast
    )
    start_counting(sim)
    result = add_energy(sim.run(10), sim, spec, UNIT)
    # t_ref = 3 local units are 3 / 1.1 global ms, less 0.5 ms on the air
    assert result.agents.loc[0, "sleep_s"] == pytest.approx(3 / 1.1 * 1e-3 - 0.0005)


def test_refractory_time_keeps_each_broadcasts_t_ref():
    from wospp_des.engine.energy import simpy_counts
    from wospp_des.engine.kernel import Phase
    from wospp_des.primitives import primitive_class

    graph = nx.Graph()
    graph.add_node(0)
    sim = Simulation(graph, primitive_class("synchronization"), params=PARAMS, seed=2, trace=True)
    start_counting(sim)
    later = Params(t_ref=7, t_activate=1, tp_max=20)
    sim.call_at(50, lambda: sim.set_params(later), Phase.BEFORE)
    result = sim.run(200)
    sent = result.trace.loc[result.trace.event == "broadcast", "time"].to_numpy()
    before, after = int((sent < 50).sum()), int((sent >= 50).sum())
    assert before >= 1 and after >= 5
    # each broadcast is refractory for the t_ref of its time; the last one is cut at 200
    assert sim.agents[0].refractory_time == 3 * before + 7 * after
    cut = max(0.0, sent[-1] + 7 - 200)
    assert simpy_counts(sim).refractory[0] == 3 * before + 7 * after - cut
