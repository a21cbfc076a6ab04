"""The graphs, fixtures and state intervals of wospp_des.testing."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd
import pytest

from wospp_des.analysis.drawing import agent_states
from wospp_des.engine.faults import apply_faults
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.primitives import LocalizeObject, SizeEstimation
from wospp_des.testing import (
    directed_graph,
    lossy_graph,
    random_disc_graph,
    run_traced,
    small_graph,
    state_intervals,
)

from helpers.primitives import OneShot


def test_the_random_graph_fixtures_give_seeded_connected_swarms(
    wospp_random_graph, wospp_directed_graph, wospp_lossy_graph
):
    g = wospp_random_graph(n=25, radius=2.0, seed=4)
    assert g.number_of_nodes() == 25 and nx.is_connected(g)
    assert all("pos" in d for _, d in g.nodes(data=True))
    assert nx.utils.graphs_equal(g, random_disc_graph(25, 2.0, seed=4))
    assert not nx.utils.graphs_equal(g, random_disc_graph(25, 2.0, seed=5))

    d = wospp_directed_graph(n=25, one_way=0.3, seed=4)
    assert d.is_directed() and nx.is_strongly_connected(d)
    one_way = [(u, v) for u, v in d.edges if not d.has_edge(v, u)]
    pairs = nx.Graph(d.to_undirected()).number_of_edges()
    # each link one-way with probability 0.3; with this many links the share is not 0 or 1
    assert 0 < len(one_way) < pairs
    assert nx.utils.graphs_equal(d, directed_graph(25, one_way=0.3, seed=4))

    lossy = wospp_lossy_graph(n=25, p_loss=(0.1, 0.4), seed=4)
    losses = [p for *_, p in lossy.edges(data="p_loss")]
    assert len(losses) == lossy.number_of_edges() and 0.1 <= min(losses) <= max(losses) <= 0.4
    assert len(set(losses)) == len(losses)


def test_graph_builders_refuse_bad_arguments():
    with pytest.raises(ValueError, match="one_way"):
        directed_graph(one_way=1.5)
    with pytest.raises(ValueError, match="p_loss"):
        lossy_graph(p_loss=(0.5, 0.1))
    with pytest.raises(ValueError, match="unknown small graph kind 'tree'"):
        small_graph("tree", 3)


def test_a_lossy_graph_loses_pings_on_its_links():
    g = lossy_graph(20, 2.0, p_loss=(0.5, 0.5), seed=1)
    res = run_traced(g, "size_estimation", "2 tp_max", tp_max=50, seed=1)
    lost, heard = res.summary["pings_lost"], res.summary["pings_sent"]
    # half of the pings are lost: over more than 1,000 pings the share's standard error
    # is below 0.016, so 0.45..0.55 is more than 3 standard errors either side
    assert heard > 1000 and 0.45 < lost / heard < 0.55


def test_run_traced_takes_params_and_channel_objects_and_changes_their_fields():
    from wospp_des.engine.channel import ChannelSpec

    g = small_graph("line", 3)
    res = run_traced(
        g,
        OneShot,
        20,
        params=Params(t_ref=9, tp_max=10),
        channel=ChannelSpec(delay=2),
        t_ref=3,
        options={"start": {0: 1}},
    )
    ev = res.trace[res.trace["agent"] == 1]
    # agent 0 broadcasts at 2; the ping reaches agent 1 two steps later
    assert ev["time"].iloc[0] == 4.0
    # agent 0's refractory period is the t_ref given last, 3: inactive at 2 + 3
    assert (
        5.0
        in res.trace.loc[
            (res.trace["agent"] == 0) & (res.trace["event"] == "inactive"), "time"
        ].tolist()
    )


def _states_at(intervals: pd.DataFrame, agents, times) -> pd.DataFrame:
    """The state of each agent at each time from the intervals (after every event at t)."""
    out = pd.DataFrame(index=pd.Index([float(t) for t in times], name="time"), columns=list(agents))
    for agent, rows in intervals.groupby("agent"):
        for t in times:
            # the state at t is the last interval that started at or before t
            out.loc[float(t), agent] = rows.loc[rows["start"] <= t, "state"].astype(str).iloc[-1]
    return out


def _fault_run():
    g = random_disc_graph(12, 1.5, seed=3)
    sim = Simulation(g, SizeEstimation, params=Params(tp_max=20), seed=2, trace=True)
    apply_faults(sim, {"fail_at": {"time": 30, "count": 4}, "join_at": {"time": 60, "count": 2}})
    return sim.run(100)


@pytest.mark.parametrize(
    "make",
    [
        lambda: run_traced(small_graph("ring", 6), OneShot, 60, t_ref=6, options={"start": {0: 3}}),
        _fault_run,
        lambda: run_traced(small_graph("grid", 3), LocalizeObject, 200, tp_max=20, seed=1),
    ],
    ids=["one wave", "faults", "silent initiations"],
)
def test_state_intervals_give_the_states_the_pictures_read(make):
    res = make()
    iv = state_intervals(res)
    assert list(iv.columns) == ["agent", "state", "start", "end"]
    agents = res.agents["agent"].tolist()
    assert sorted(iv["agent"].unique().tolist()) == sorted(agents)
    # the intervals of each agent tile [0, horizon] without gaps or overlaps
    for _, rows in iv.groupby("agent"):
        assert rows["start"].iloc[0] == 0 and rows["end"].iloc[-1] == res.summary["horizon"]
        assert (rows["start"].to_numpy()[1:] == rows["end"].to_numpy()[:-1]).all()
        assert (rows["end"] >= rows["start"]).all()
    times = np.arange(0, res.summary["horizon"] + 1)
    expected = agent_states(res.trace, agents, times)
    pd.testing.assert_frame_equal(_states_at(iv, agents, times), expected, check_dtype=False)


def test_a_ring_wave_gives_each_agent_one_active_and_one_refractory_interval():
    res = run_traced(small_graph("ring", 6), OneShot, 60, t_ref=6, options={"start": {0: 3}})
    iv = state_intervals(res)
    active = iv[iv["state"] == "active"].set_index("agent")
    # hop distance from agent 0 on a ring of 6, one step per hop, active for one step
    hops = {0: 0, 1: 1, 5: 1, 2: 2, 4: 2, 3: 3}
    assert {int(a): t - 3 for a, t in active["start"].items()} == hops
    assert ((active["end"] - active["start"]) == 1).all()
    refr = iv[iv["state"] == "refractory"]
    assert ((refr["end"] - refr["start"]) == 6).all() and len(refr) == 6


def test_state_intervals_of_a_stored_trace_carry_the_run_id(tmp_path):
    res = run_traced(small_graph("line", 3), OneShot, 20, options={"start": {0: 1}})
    a, b = res.trace.assign(run_id="a"), res.trace.assign(run_id="b")
    path = tmp_path / "traces.parquet"
    pd.concat([a, b]).to_parquet(path)
    iv = state_intervals(path, horizon=20)
    assert list(iv.columns) == ["run_id", "agent", "state", "start", "end"]
    one = state_intervals(res)
    for run in ("a", "b"):
        got = iv[iv["run_id"] == run].drop(columns="run_id").reset_index(drop=True)
        pd.testing.assert_frame_equal(got, one, check_dtype=False)
