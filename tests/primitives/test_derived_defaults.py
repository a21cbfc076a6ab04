"""Defaults derived from the graph or other parameters, checked against their formula.

Each default is computed on graphs whose properties are known in closed form, not read
back from the code that computes it: the hop diameter D of a path of n agents is n - 1,
of an r x c grid r + c - 2, of a ring of n floor(n / 2); a geometric graph built at
range 2 has perception range r = 2, so a default "r / 6" differs from "1 / 6" and from
"r / 3". A default written with the wrong term (2 pi D / tp_max for 2 pi (D + 1) /
tp_max, a step of r / 3, the range instead of the step) fails here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import wospp_des as w
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.metrics import hop_diameter
from wospp_des.primitives import get
from wospp_des.topology.generators import geometric_graph, grid, line, ring

#: (graph, its hop diameter by construction)
GRAPHS = [
    ("line(2)", line(2), 1),
    ("line(6)", line(6), 5),
    ("line(11)", line(11), 10),
    ("grid(3x4)", grid(3, 4), 3 + 4 - 2),
    ("grid(2x7)", grid(2, 7), 2 + 7 - 2),
    ("ring(9)", ring(9), 4),
    ("ring(10)", ring(10), 5),
]


@pytest.mark.parametrize(("label", "graph", "diameter"), GRAPHS, ids=[g[0] for g in GRAPHS])
def test_hop_diameter_of_known_graphs(label, graph, diameter):
    assert hop_diameter(graph) == diameter
    # the double-sweep bound used beyond exact_up_to is exact on trees (paths)
    if label.startswith("line"):
        assert hop_diameter(graph, exact_up_to=1) == diameter


@pytest.mark.parametrize("engine", ["simpy", "vector"])
@pytest.mark.parametrize(("label", "graph", "diameter"), GRAPHS, ids=[g[0] for g in GRAPHS])
def test_sync_threshold_default_is_two_pi_diameter_plus_one_over_tp_max(
    label, graph, diameter, engine
):
    tp_max = 80
    res = Simulation(
        graph, get("synchronization"), params=Params(t_ref=5, tp_max=tp_max), seed=1, engine=engine
    ).run(2 * tp_max)
    assert res.summary["sync_threshold"] == pytest.approx(2 * math.pi * (diameter + 1) / tp_max)


def test_sync_threshold_option_is_used_as_given():
    res = w.simulate(
        "synchronization", graph=line(6), t_ref=5, tp_max=80, horizon=160, threshold=1.25
    )
    assert res.summary["sync_threshold"] == 1.25


@pytest.mark.parametrize(("tp_max", "every"), [(5, 1), (19, 1), (20, 2), (100, 10), (135, 13)])
def test_default_sampling_interval_is_tp_max_over_ten_at_least_one(tp_max, every):
    res = w.simulate("synchronization", graph=line(4), t_ref=2, tp_max=tp_max, horizon=3 * tp_max)
    times = sorted(set(res.metrics["time"]))
    assert times[:3] == [0, every, 2 * every]


def _range_two_grid():
    pts = np.array([grid(3, 3).nodes[i]["pos"] for i in range(9)]) * 2.0
    g = geometric_graph(pts, r=2.0)
    assert g.graph["range"] == 2.0 and g.number_of_edges() == 12
    return g


def _bound(name, **options):
    sim = Simulation(
        _range_two_grid(), get(name, **options), params=Params(t_ref=5, tp_max=50), seed=0
    )
    sim.run(10)
    return sim


@pytest.mark.parametrize("name", ["aggregation", "gas_expansion", "follow_leader"])
def test_locomotion_step_default_is_a_sixth_of_the_range(name):
    sim = _bound(name)
    assert sim.primitive.r == 2.0
    assert sim.primitive.step == pytest.approx(2.0 / 6.0)
    assert sim.channel.range == 2.0  # perception range default: the topology's range


def test_locomotion_options_override_the_derived_defaults():
    sim = _bound("aggregation", step=0.5, perception_range=1.5)
    assert sim.primitive.step == 0.5 and sim.channel.range == 1.5


def test_aggregation_step_scale_and_sense_range_defaults():
    sim = _bound("aggregation", step_scale=3.0)
    assert sim.primitive.step == pytest.approx(3.0 * 2.0 / 6.0)
    assert sim.primitive.sense == 2.0  # sense_range default: r
    assert _bound("aggregation", sense_range=0.7).primitive.sense == 0.7


def test_follow_leader_speed_and_follow_range_defaults():
    sim = _bound("follow_leader")
    assert sim.primitive.speed == pytest.approx((2.0 / 6.0) / 50)  # step / tp_max
    assert sim.primitive.follow_range == 2.0  # the perception range
    sim = _bound("follow_leader", perception_range=1.5)
    assert sim.primitive.follow_range == 1.5
