"""The link table both engines read (wospp_des.engine.links): whole-number delays.

A per-edge delay stored as ``1.0`` (GraphML and the other loaders store floats) is the
integer 1 on both engines: the vector engine runs such a graph, with the SimPy engine's
results bit for bit, and a delay that is not a whole number is refused at validation.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from wospp_des.cli.main import main
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.links import LinkTable, is_whole, whole_delay
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError, TopologyError
from wospp_des.experiment.validate import load_config
from wospp_des.primitives import SizeEstimation, Synchronization
from wospp_des.topology.kinds import build_topology

from helpers.vector import assert_same_result


@pytest.mark.parametrize(
    ("value", "whole"),
    [
        (1, True),
        (1.0, True),
        (np.float64(3.0), True),
        (np.int32(2), True),
        (0.5, False),
        (float("inf"), False),
        (float("nan"), False),
        (True, False),
    ],
)
def test_is_whole(value, whole):
    assert is_whole(value) is whole


def test_whole_delay_gives_ints_and_keeps_the_rest():
    assert type(whole_delay(2.0)) is int and whole_delay(2.0) == 2
    assert whole_delay(0.5) == 0.5 and whole_delay(None) is None


def _ring(delay) -> nx.Graph:
    g = nx.cycle_graph(8)
    for u, v in g.edges:
        g.edges[u, v]["delay"] = delay
    g.edges[0, 1]["delay"] = 2 * delay
    return g


def _graphml(tmp_path, delay):
    path = tmp_path / "net.graphml"
    nx.write_graphml(_ring(delay), path)
    return path


def test_graphml_delays_read_as_floats_are_integers_in_the_link_table(tmp_path):
    g = build_topology(
        {"kind": "graphml", "path": str(_graphml(tmp_path, 1.0))}, rng=np.random.default_rng(0)
    )
    stored = {d["delay"] for _, _, d in g.edges(data=True)}
    assert all(isinstance(d, float) for d in stored)  # what the loader stores
    table = LinkTable.of(g, ChannelSpec())
    assert table.delay is not None
    assert {type(d) for row in table.delay for d in row} == {int}


def test_float_whole_delays_give_the_results_of_integer_delays_on_both_engines():
    kw = {"seed": 3, "trace": True}
    ref = Simulation(_ring(1), SizeEstimation, **kw).run(60)
    for engine in ("simpy", "vector"):
        got = Simulation(_ring(1.0), SizeEstimation, engine=engine, **kw).run(60)
        assert_same_result(ref, got)


def test_vector_engine_refuses_a_fractional_edge_delay_by_name():
    with pytest.raises(ConfigError, match=r"channel\.delay.*edge 0->7 has delay 0.5.*whole number"):
        Simulation(_ring(0.5), Synchronization, engine="vector")


def test_bad_edge_delays_are_refused_naming_the_edge():
    g = _ring(1)
    g.edges[2, 3]["delay"] = -1
    with pytest.raises(TopologyError, match=r"edge 2->3.*delay"):
        LinkTable.of(g, ChannelSpec())


def test_received_powers_are_read_only_when_asked():
    g = _ring(1)
    g.edges[2, 3]["rssi"] = -71.5
    assert LinkTable.of(g, ChannelSpec()).rssi is None
    rssi = LinkTable.of(g, ChannelSpec(), with_power=True).rssi
    assert rssi is not None and rssi[2][list(g.adj[2]).index(3)] == -71.5


def _config(tmp_path, delay, engine="vector"):
    path = _graphml(tmp_path, delay)
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f'[experiment]\nname = "d"\nseeds = 1\nhorizon = 40\nengine = "{engine}"\n'
        f'[primitive]\nname = "synchronization"\n'
        f'[topology]\nkind = "graphml"\npath = "{path.name}"\n'
    )
    return cfg


def test_validation_refuses_a_fractional_edge_delay_on_the_vector_engine(tmp_path):
    with pytest.raises(ConfigError, match=r"channel\.delay.*whole number") as err:
        load_config(_config(tmp_path, 0.5))
    assert err.value.key == "channel.delay"
    load_config(_config(tmp_path, 0.5, engine="simpy"))  # the SimPy engine models it
    load_config(_config(tmp_path, 1.0))  # a whole number stored as a float is fine


def test_dry_run_fails_with_status_2_naming_the_field(tmp_path, capsys):
    assert main(["run", str(_config(tmp_path, 0.5)), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "channel.delay" in err and "c.toml" in err
