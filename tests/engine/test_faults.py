"""Faults and membership: failures, joins, merging swarms, and size estimation tracking.

The response-time check (``slow``) uses N=60 agents in a disc of radius 2.5 r with
t_ref=5 and tp_max=400 (scaled down from the figure-8 tp_max=1000 for CI time; the
swarm is denser than figure 8's so that the survivors mostly stay connected).

Pings sent to a failed agent appear in the trace as ``busy`` (not heard).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest

import wospp_des as w
from wospp_des.api import topology_rng
from wospp_des.engine.faults import Faults, apply_faults
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY, SizeEstimation
from wospp_des.topology.generators import geometric_graph


def _sim(n=40, radius=2.5, seed=1, primitive="size_estimation", tp_max=200, **kw):
    g = w.random_disc(n, radius, rng=topology_rng(seed))
    return w.Simulation(
        g, REGISTRY[primitive], params=w.Params(t_ref=5, tp_max=tp_max), seed=seed, **kw
    )


def test_fail_at_fraction_picks_the_right_number_deterministically():
    picked = []
    for _ in range(2):
        sim = _sim(trace=True)
        sch = apply_faults(sim, {"fail_at": {"time": 1000, "fraction": 0.25}})
        res = sim.run(2000)
        log = sch.table()
        assert len(log) == 10 and set(log["time"]) == {1000.0}
        picked.append(sorted(log["agent"]))
        dead = set(log["agent"])
        tr = res.trace
        after = tr[(tr["time"] > 1000) & tr["agent"].isin(dead)]
        # Only rows recorded in advance (inactive) and pings not heard (busy).
        assert set(after["event"].astype(str)) <= {"inactive", "busy"}
        assert (tr.loc[tr["event"] == "fail", "agent"].isin(dead)).sum() == 10
        assert res.summary["n_true"] == 30
    assert picked[0] == picked[1]


def test_failed_agents_neither_send_nor_hear():
    sim = _sim(trace=True)
    apply_faults(sim, {"fail_at": {"time": 500, "agents": [0, 1, 2]}})
    tr = sim.run(1500).trace
    late = tr[tr["time"] > 500]
    own = late.loc[late["agent"].isin([0, 1, 2]), "event"].astype(str)
    assert set(own) <= {"inactive", "busy"}
    assert not late["sender"].isin([0, 1, 2]).any()


def test_absent_agents_join_later_and_take_part():
    sim = _sim(trace=True)
    sch = apply_faults(
        sim,
        {"absent": {"agents": [5, 6]}, "join_at": {"time": "2 tp_max", "agents": [5]}},
    )
    tr = sim.run("5 tp_max").trace
    ev5 = tr[tr["agent"] == 5]
    assert ev5["event"].iloc[0] == "fail" and ev5["time"].iloc[0] == 0
    assert (ev5.loc[ev5["event"] == "join", "time"] == 400).all()
    assert (ev5.loc[ev5["event"].isin(["relay", "initiate"]), "time"] > 400).any()
    ev6 = tr.loc[tr["agent"] == 6, "event"].astype(str)
    assert set(ev6) == {"fail", "busy"}
    alive = sch.alive_table()
    assert alive["alive"].tolist() == [38, 39]


def test_rates_are_keyed_and_keep_membership_changing():
    spec = {"fail_rate": 1e-3, "join_rate": 2e-3}
    tables = []
    for _ in range(2):
        sim = _sim(seed=2)
        sch = apply_faults(sim, spec)
        sim.run(3000)
        tables.append(sch.table())
    pd.testing.assert_frame_equal(tables[0], tables[1])
    t = tables[0]
    assert {"fail_rate", "join_rate"} <= set(t["cause"])
    # Each agent alternates fail, join, fail, ...
    for _agent, rows in t.groupby("agent"):
        ev = rows["event"].tolist()
        assert all(a != b for a, b in itertools.pairwise(ev))
    # Stationary alive fraction is join/(fail+join) = 2/3; loose check.
    alive = sch.alive_table()
    assert 15 < alive["alive"].iloc[-1] <= 40


def test_fault_config_validation():
    with pytest.raises(ConfigError, match="faults: unknown key"):
        Faults.from_dict({"fail_when": 3})
    with pytest.raises(ConfigError, match="fraction"):
        Faults.from_dict({"fail_at": {"time": 10, "fraction": 1.5}})
    with pytest.raises(ConfigError, match=r"fail_at\[0\] needs one of"):
        Faults.from_dict({"fail_at": [{"time": 10}]})
    with pytest.raises(ConfigError, match="time"):
        Faults.from_dict({"join_at": {"fraction": 1.0}})
    with pytest.raises(ConfigError, match="tp_max"):
        Faults.from_dict({"join_at": {"time": "3 tpmax", "fraction": 1.0}})
    with pytest.raises(ConfigError, match="fail_rate"):
        Faults.from_dict({"fail_rate": -0.1})
    with pytest.raises(ConfigError, match="attr and value"):
        Faults.from_dict({"absent": {"attr": "cluster"}})
    assert Faults.from_dict(None).empty
    f = Faults.from_dict(
        {"fail_at": [{"time": 5, "count": 2}, {"time": "2 tp_max", "fraction": 0.1}]}
    )
    assert len(f.fail_at) == 2 and f.fail_at[1].time == "2 tp_max"


def test_faults_must_be_applied_before_the_run():
    sim = _sim()
    sim.run(10)
    with pytest.raises(RuntimeError, match="before it runs"):
        apply_faults(sim, {"fail_rate": 0.01})


def _two_swarms(n1: int, n2: int, radius: float, distance: float, seed: int):
    """Two disc swarms side by side in one graph (node attribute ``cluster``)."""
    rng = np.random.default_rng(seed)

    def disc(n, cx):
        while True:
            rho = radius * np.sqrt(rng.random(n))
            th = 2 * np.pi * rng.random(n)
            pts = np.column_stack([cx + rho * np.cos(th), rho * np.sin(th)])
            import networkx as nx

            if nx.is_connected(geometric_graph(pts)):
                return pts

    g = geometric_graph(np.vstack([disc(n1, 0.0), disc(n2, distance)]))
    for v in g.nodes:
        g.nodes[v]["cluster"] = 0 if v < n1 else 1
    return g


def test_second_swarm_merging_raises_the_size_estimate():
    """30 agents, 30 more join at 10 tp_max (window 4): the estimate roughly doubles.

    Measured (seed 5): 19.9 just before the merge, 29.7 at 12 tp_max, 32.0 at 20 tp_max
    (60 agents: waves collide more, so the estimate is further below N).
    """
    g = _two_swarms(30, 30, 2.0, 3.0, seed=5)
    import networkx as nx

    assert nx.is_connected(g)
    sim = w.Simulation(
        g,
        SizeEstimation,
        params=w.Params(t_ref=5, tp_max=600),
        seed=5,
        options={"window": 4},
        sample_every=60,
    )
    apply_faults(
        sim,
        {
            "absent": {"attr": "cluster", "value": 1},
            "join_at": {"time": "10 tp_max", "attr": "cluster", "value": 1},
        },
    )
    res = sim.run("20 tp_max")
    s = res.series["n_est_mean"]
    before = s.loc[9 * 600]
    assert 15 < before < 30
    assert s.loc[20 * 600] > 1.5 * before
    assert res.summary["n_true"] == 60


# -- response time of size estimation ----------------------------------------------------
TP = 400
T_FAIL = 8 * TP


def _size_series(seed: int, window: int | None) -> pd.Series:
    g = w.random_disc(60, 2.5, rng=topology_rng(seed))
    sim = w.Simulation(
        g,
        SizeEstimation,
        params=w.Params(t_ref=5, tp_max=TP),
        seed=seed,
        options={"window": window},
        sample_every=TP // 20,
    )
    apply_faults(sim, {"fail_at": {"time": T_FAIL, "fraction": 0.5}})
    return sim.run(16 * TP).series["n_est_mean"]


def _response(s: pd.Series, old: float, new: float, share: float) -> float:
    """Time after the fault (units of tp_max) until ``share`` of the way old -> new."""
    hit = s[(s.index > T_FAIL) & (s <= old - share * (old - new))]
    return (hit.index[0] - T_FAIL) / TP if len(hit) else math.inf


@pytest.mark.slow
def test_size_estimate_follows_half_the_swarm_failing():
    """N = 60 -> 30 at 8 tp_max. Response time k (in tp_max) of the mean estimate.

    The new level is the windowed estimate's mean over the last 4 tp_max of the run
    (the same agents fail in both runs: the choice is keyed). Measured over seeds 0-7:
    window 4 gets half-way in k = 1.05-1.45 and 90 % of the way in k = 1.9-3.35; the
    paper's full mean needs k >= 7.65 to get half-way (3 of 8 seeds not within the
    8 tp_max left): about the 8 tp_max of history before the fault, since the mean of
    all stored counts moves as slowly as it has accumulated.
    """
    k_win50, k_win90, k_full50 = [], [], []
    for seed in range(5):
        win = _size_series(seed, 4)
        full = _size_series(seed, None)
        new = float(win[win.index >= 12 * TP].mean())
        assert new < 0.8 * win.loc[T_FAIL]
        k_win50.append(_response(win, win.loc[T_FAIL], new, 0.5))
        k_win90.append(_response(win, win.loc[T_FAIL], new, 0.9))
        k_full50.append(_response(full, full.loc[T_FAIL], new, 0.5))
    assert max(k_win50) <= 2.0
    assert max(k_win90) <= 4.5
    assert min(k_full50) >= 6.0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_schedule_follows_the_shared_fault_rule(seed):
    """The SimPy schedule's choices are the engine-free rule's (``Selector.choose``,
    ``rate_steps``), computed here from labels, node attributes and the fault key
    alone: the subset a ``fail_at`` fraction fails, and each first ``fail_rate``
    failure at the time its keyed lifetime gives. A schedule that draws otherwise (its
    own ranking, another purpose or draw count) differs from the rule."""
    from wospp_des.engine.faults import rate_steps

    sim = _sim(n=30, seed=seed)
    rate, at = 0.002, 150.0
    spec = Faults.from_dict({"fail_at": {"time": at, "fraction": 0.4}, "fail_rate": rate})
    schedule = spec.apply(sim)
    sim.run(400)
    log = schedule.table()
    labels = [a.label for a in sim.agents]
    key = sim.keys.fault
    first = {i: rate_steps(rate, key, True, i, 0) for i in range(len(labels))}
    before = sorted(i for i in first if first[i] < at)
    pool = [i for i in range(len(labels)) if i not in before]
    picked = spec.fail_at[0].select.choose(pool, labels, sim.graph.nodes, key, 1)
    got = log[log["cause"] == "fail_at"]
    assert got["time"].eq(at).all()
    assert sorted(got["agent"]) == sorted(labels[i] for i in picked) and picked
    rated = log[log["cause"] == "fail_rate"]
    # no joins: every agent the fraction spared fails once, at its first lifetime
    expected = {labels[i]: first[i] for i in range(len(labels)) if i not in picked}
    expected = {a: t for a, t in expected.items() if t <= 400}
    assert expected and dict(zip(rated["agent"], rated["time"], strict=True)) == expected
