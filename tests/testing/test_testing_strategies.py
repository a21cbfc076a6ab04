"""The hypothesis strategies of wospp_des.testing.strategies, and the plugin staying light."""

from __future__ import annotations

import networkx as nx
import pytest
from hypothesis import given, settings

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.testing import (
    assert_no_hearing_while_busy,
    assert_relays_follow_broadcasts,
    run_traced,
)
from wospp_des.testing.strategies import GRAPH_KINDS, channels, graphs, params, seeds


@settings(max_examples=30, deadline=None)
@given(g=graphs(max_nodes=10))
def test_drawn_graphs_are_connected_and_have_positions(g):
    assert 1 <= g.number_of_nodes() <= 10
    if g.is_directed():
        assert nx.is_strongly_connected(g)
    else:
        assert nx.is_connected(g)
    assert all("pos" in d for _, d in g.nodes(data=True))


@pytest.mark.parametrize("kind", GRAPH_KINDS)
def test_every_kind_can_be_drawn(kind):
    seen = []

    @settings(max_examples=5, deadline=None)
    @given(g=graphs(kinds=[kind], min_nodes=4, max_nodes=9))
    def draw(g):
        seen.append(g)

    draw()
    assert seen
    for g in seen:
        assert g.is_directed() == (kind == "directed")
        assert all("p_loss" in d for *_, d in g.edges(data=True)) == (kind == "lossy")
        if kind == "grid":
            assert g.number_of_nodes() in (4, 9)
        else:
            assert 4 <= g.number_of_nodes() <= 9


@settings(max_examples=30, deadline=None)
@given(
    p=params(t_ref=(2, 4), tp_max=(10, 12), expiry=("defer", "skip")),
    c=channels(p_loss=(0.1, 0.2), delay=(1, 2)),
    seed=seeds(),
)
def test_drawn_parameters_stay_in_their_ranges(p, c, seed):
    assert isinstance(p, Params) and isinstance(c, ChannelSpec)
    assert 2 <= p.t_ref <= 4 and 10 <= p.tp_max <= 12 and p.expiry in ("defer", "skip")
    assert 0.1 <= c.p_loss <= 0.2 and c.delay in (1, 2)
    assert 0 <= seed < 2**32


def test_bad_strategy_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown graph kinds"):
        graphs(kinds=["tree"])
    with pytest.raises(ValueError, match="min_nodes"):
        graphs(min_nodes=5, max_nodes=2)


@settings(max_examples=15, deadline=None)
@given(
    g=graphs(kinds=["disc", "directed", "lossy", "ring"], max_nodes=8),
    p=params(),
    c=channels(delay=(0, 2)),
    seed=seeds(),
)
def test_the_strategies_drive_a_property_test_of_the_engine(g, p, c, seed):
    res = run_traced(g, "size_estimation", "3 tp_max", params=p, channel=c, seed=seed)
    assert_no_hearing_while_busy(res)
    assert_relays_follow_broadcasts(res, g, delay=c.delay)
