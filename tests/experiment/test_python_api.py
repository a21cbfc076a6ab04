"""The Python API does what the command line does: names, channels, topologies, warnings."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import wospp_des as w
from wospp_des.engine.simulation import Simulation as EngineSimulation
from wospp_des.errors import ConfigError, TopologyError
from wospp_des.primitives import LeaderElection
from wospp_des.topology import build_topology, ring

PARAMS = w.Params(t_ref=8, tp_max=20)
BURSTY = {"p_good_bad": 0.2, "p_bad_good": 0.2, "loss_good": 0.0, "loss_bad": 0.9}


def _quiet_run(sim, horizon=200):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning at all for these runs
        return sim.run(horizon)


@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_simulation_takes_a_primitive_by_name(engine):
    by_name = w.Simulation(ring(8), "leader_election", params=PARAMS, seed=2, engine=engine)
    by_class = EngineSimulation(ring(8), LeaderElection, params=PARAMS, seed=2, engine=engine)
    assert _quiet_run(by_name).summary == _quiet_run(by_class).summary
    with pytest.raises(ConfigError, match="leader_election"):  # the suggestion
        w.Simulation(ring(8), "leader_electon", params=PARAMS)


def test_simulate_takes_the_loss_model_and_a_topology_spec():
    kwargs = {"t_ref": 8, "tp_max": 20, "seed": 4, "horizon": 200}
    spec = {"kind": "ring", "n": 8}
    bursty = w.simulate(
        "leader_election",
        topology=spec,
        loss_model="gilbert_elliott",
        gilbert_elliott=BURSTY,
        **kwargs,
    )
    channel = w.ChannelSpec(loss_model="gilbert_elliott", gilbert_elliott=BURSTY)
    alike = EngineSimulation(ring(8), LeaderElection, params=PARAMS, channel=channel, seed=4)
    assert bursty.summary == alike.run(200).summary
    assert bursty.summary["pings_lost"] > 0
    assert w.simulate("leader_election", topology=spec, **kwargs).summary["pings_lost"] == 0
    with pytest.raises(TypeError, match="not both"):
        w.simulate("leader_election", graph=ring(8), topology=spec)


def test_build_topology_needs_an_rng_only_to_draw(tmp_path):
    path = tmp_path / "pos.csv"
    path.write_text("id,x,y\n0,0,0\n1,1,0\n2,2,0\n")
    g = build_topology({"kind": "positions_csv", "path": str(path), "r": 1.5})
    assert sorted(g.edges) == [(0, 1), (1, 2)]
    assert build_topology({"kind": "intel_lab"}).number_of_nodes() == 53
    with pytest.raises(TopologyError, match="draws at random"):
        build_topology({"kind": "random_disc", "n": 5, "radius": 1.0})
    with pytest.raises(TopologyError, match="draws at random"):
        build_topology(
            {"kind": "positions_csv", "path": str(path), "link_model": "log_normal", "d50": 1}
        )
    seeded = build_topology({"kind": "random_disc", "n": 5, "radius": 1.0, "seed": 3})
    drawn = build_topology(
        {"kind": "random_disc", "n": 5, "radius": 1.0}, rng=np.random.default_rng(3)
    )
    assert seeded.nodes(data=True) == drawn.nodes(data=True)


def test_a_run_with_reentries_warns_and_one_without_does_not():
    # undirected ring of 8, delay 0: with t_ref = 1 a neighbour's echo comes back
    sim = w.Simulation(ring(8), "leader_election", params=w.Params(t_ref=1, tp_max=20), seed=0)
    with pytest.warns(w.ReentryWarning, match="re-entered") as caught:
        res = sim.run(100)
    assert res.summary["reentries"] > 0 and len(caught) == 1
    _quiet_run(w.Simulation(ring(8), "leader_election", params=PARAMS, seed=0))


def test_run_config_warns_once_for_the_sweep(tmp_path):
    config = {
        "experiment": {"name": "echo", "seeds": 2, "horizon": 100},
        "primitive": {"name": "leader_election"},
        "params": {"t_ref": 1, "tp_max": 20},
        "topology": {"kind": "ring", "n": 8},
        "sweep": {"params.t_ref": [1, 8]},
    }
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = w.run_config(config, tmp_path / "out")
    reentry = [c for c in caught if issubclass(c.category, w.ReentryWarning)]
    assert len(reentry) == 1, [str(c.message) for c in reentry]
    hit = int((res.runs["reentries"] > 0).sum())
    assert hit == 2 and f"in {hit} of 4 run(s)" in str(reentry[0].message)
