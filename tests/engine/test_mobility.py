"""The mobile channel (neighbours from moving positions) and the geometry metrics."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import simpy
from hypothesis import given, settings
from hypothesis import strategies as st

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.kernel import Kernel
from wospp_des.engine.mobility import (
    MobileChannel,
    SpatialHash,
    centroid,
    disc_components,
    hull_area,
    mean_bearing,
    nearest_neighbour_mean,
    r_rms,
)
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError
from wospp_des.primitives import Aggregation, FollowLeader
from wospp_des.topology import random_disc

coords = st.floats(-4.0, 4.0, allow_nan=False, allow_infinity=False)


def make_channel(points, r=1.0, spec=None) -> MobileChannel:
    g = nx.Graph(range=r)
    for i, (x, y) in enumerate(points):
        g.add_node(i, pos=(x, y))
    kernel = Kernel(simpy.Environment())
    return MobileChannel(g, spec or ChannelSpec(), keyed.Keys(0), kernel, [0.0] * len(points))


def brute(points, i, r):
    xi, yi = points[i]
    return [
        j for j, (x, y) in enumerate(points) if j != i and (x - xi) ** 2 + (y - yi) ** 2 <= r * r
    ]


@settings(max_examples=60, deadline=None)
@given(
    points=st.lists(st.tuples(coords, coords), min_size=1, max_size=25),
    moves=st.lists(st.tuples(st.integers(0, 24), coords, coords), max_size=40),
    r=st.sampled_from([0.5, 1.0, 1.7]),
)
def test_neighbours_match_brute_force_after_random_moves(points, moves, r):
    ch = make_channel(points, r)
    pts = list(points)
    for i, x, y in moves:
        i %= len(pts)
        ch.move(i, x, y)
        pts[i] = (x, y)
    for i in range(len(pts)):
        assert ch.targets(i) == brute(pts, i, r)


@settings(max_examples=30, deadline=None)
@given(
    points=st.lists(st.tuples(coords, coords), min_size=2, max_size=20),
    moves=st.lists(st.tuples(st.integers(0, 19), coords, coords), max_size=20),
)
def test_reduced_range_and_other_radii_match_brute_force(points, moves):
    ch = make_channel(points, 1.0)
    pts = list(points)
    ch.set_range(0.6)
    for i, x, y in moves:
        i %= len(pts)
        ch.move(i, x, y)
        pts[i] = (x, y)
    for i in range(len(pts)):
        assert ch.targets(i) == brute(pts, i, 0.6)
        assert ch.neighbours(i, 0.3) == brute(pts, i, 0.3)


def test_shared_space_sees_moves_of_the_other_channel():
    pts = [(0.0, 0.0), (3.0, 0.0)]
    a = make_channel(pts)
    b = make_channel(pts)
    b.set_range(0.5)
    b.share_space(a)
    assert a.targets(0) == [] and b.targets(0) == []
    a.move(1, 0.4, 0.0)
    assert b.x[1] == 0.4
    assert a.targets(0) == [1] and b.targets(0) == [1]
    b.move(1, 0.8, 0.0)
    assert a.targets(0) == [1] and b.targets(0) == []


def test_moves_are_local_updates_not_rebuilds():
    ch = make_channel([(0.1, 0.1), (0.2, 0.2), (5.5, 5.5)])
    h = ch.space.hash_for(1.0)
    ch.move(0, 0.3, 0.4)  # same cell: nothing re-filed
    assert h.of[0] == (0, 0)
    ch.move(0, 5.2, 5.9)
    assert h.of[0] == (5, 5) and (0, 0) in h.cells and h.cells[(5, 5)] == {0, 2}
    ch.move(1, 9.5, 9.5)  # the emptied cell is dropped
    assert (0, 0) not in h.cells


def test_needs_positions_and_ignores_edge_attributes():
    g = nx.path_graph(3)
    with pytest.raises(ConfigError, match="position"):
        MobileChannel(g, ChannelSpec(), keyed.Keys(0), Kernel(simpy.Environment()), [0.0] * 3)
    g = nx.Graph(range=1.0)
    g.add_node(0, pos=(0.0, 0.0))
    g.add_node(1, pos=(0.5, 0.0))
    g.add_edge(0, 1, p_loss=1.0, delay=3)
    ch = MobileChannel(g, ChannelSpec(), keyed.Keys(0), Kernel(simpy.Environment()), [0.0] * 2)
    assert ch._fast and ch.targets(0) == [1]
    with pytest.raises(ConfigError, match="perception_range"):
        ch.set_range(0)


def _two_agents(move_at: str):
    g = nx.Graph(range=1.0)
    g.add_node(0, pos=(0.0, 0.0))
    g.add_node(1, pos=(0.9, 0.0))
    g.add_edge(0, 1)
    sim = Simulation(
        g,
        FollowLeader,
        params=Params(t_ref=5, tp_max=10),
        seed=3,
        trace=True,
        sample_every=1,
        options={"leader": 0, "speed": 0.0, "move_at": move_at},
    )
    return sim.run(30)


@pytest.mark.parametrize(("move_at", "lag"), [("broadcast", 1), ("relay", 0)])
def test_follower_steps_at_its_broadcast_or_in_its_relay_block(move_at, lag):
    res = _two_agents(move_at)
    tr = res.trace
    t_relay = float(tr[(tr.event == "relay") & (tr.agent == 1)].time.min())
    x1 = res.positions[res.positions.agent == 1].set_index("time")["x"]
    first = x1[x1 < 0.9].index.min()  # the first sample in which agent 1 has moved
    # "broadcast": the step is taken when its relayed ping goes out (t_activate = 1 later)
    assert first == t_relay + lag
    assert x1[first] == pytest.approx(0.9 - 1.0 / 6.0)


def test_mobile_runs_are_deterministic_and_loss_applies():
    g = random_disc(30, 1.5, rng=np.random.default_rng(4))

    def run(p_loss):
        return Simulation(
            g,
            Aggregation,
            params=Params(t_ref=10, tp_max=50),
            channel=ChannelSpec(p_loss=p_loss),
            seed=9,
            sample_every=25,
        ).run(400)

    a, b = run(0.0), run(0.0)
    assert a.positions.equals(b.positions)
    lossy = run(1.0)
    assert lossy.summary["relays"] == 0 and lossy.summary["pings_lost"] > 0
    assert a.summary["relays"] > 0


# -- geometry metrics ---------------------------------------------------------------------
def test_centroid_and_r_rms_of_a_square():
    x, y = [1.0, -1.0, -1.0, 1.0], [1.0, 1.0, -1.0, -1.0]
    assert centroid(x, y) == (0.0, 0.0)
    assert r_rms(x, y) == pytest.approx(math.sqrt(2.0))
    assert r_rms([2.0], [3.0]) == 0.0
    assert math.isnan(r_rms([], []))


def test_hull_area_square_triangle_and_degenerate():
    assert hull_area([0, 1, 1, 0, 0.5], [0, 0, 1, 1, 0.5]) == pytest.approx(1.0)
    assert hull_area([0, 2, 0], [0, 0, 2]) == pytest.approx(2.0)
    assert hull_area([0, 1, 2], [0, 1, 2]) == 0.0  # collinear
    assert hull_area([0, 0, 1], [0, 0, 1]) == 0.0  # two distinct points
    assert hull_area([], []) == 0.0


def test_disc_components_two_clusters_and_chain():
    labels = disc_components([0, 0.5, 5, 5.5], [0, 0, 0, 0], 1.0)
    assert labels.max() + 1 == 2 and labels[0] == labels[1] != labels[2] == labels[3]
    chain = disc_components([0, 1, 2, 3], [0, 0, 0, 0], 1.0)  # exactly at range: linked
    assert chain.max() + 1 == 1
    assert disc_components([0, 1, 2, 3], [0, 0, 0, 0], 0.99).max() + 1 == 4


def test_nearest_neighbour_mean_and_mean_bearing():
    assert nearest_neighbour_mean([0, 1, 3], [0, 0, 0]) == pytest.approx((1 + 1 + 2) / 3)
    assert math.isnan(nearest_neighbour_mean([0], [0]))
    assert mean_bearing([0.0, math.pi / 2]) == pytest.approx(math.pi / 4)
    assert mean_bearing([0.0, math.pi]) is None  # cancel out: no move
    assert mean_bearing([None]) is None
    assert mean_bearing([3.0, -3.0]) == pytest.approx(math.pi)  # across the branch cut


def test_points_exactly_one_range_apart_across_two_cell_boundaries_see_each_other():
    # 0.3 / 0.3 lands on a cell boundary and -1e-99 / 0.3 just below the next one down:
    # with cells of side exactly r the two points fell in cells two apart.
    x, y = [0.0, 0.0], [0.3, -6.558291235806265e-99]
    grid = SpatialHash(x, y, 0.3)
    assert grid.within(0, 0.3) == [1]
    assert grid.within(1, 0.3) == [0]
