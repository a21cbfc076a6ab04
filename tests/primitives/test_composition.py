"""Sequential and interleaved compositions (paper section 6).

Measured, exploration routine of figure 17 (N=50 in a disc of radius 2 r; the phases of
``experiments/fig17_exploration.toml``; 5250 steps), seeds 0-29: the centroid moves
4.8-5.1 r during the follow phase (the leader travels 5 r); 28 of 30 runs end
re-aggregated and connected (r_rms 0.07-0.12 r), 2 (seeds 20, 29) split in two while
re-aggregating from the expanded state. Seeds 0-4 all re-aggregate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wospp_des.api import topology_rng
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY, Interleaved, Sequential, get
from wospp_des.primitives.composition import layer_seed
from wospp_des.topology import random_disc

EXPLORATION = [
    {"primitive": "aggregation", "duration": 1500, "t_ref": 10, "tp_max": 100},
    {"primitive": "leader_election", "duration": 500, "t_ref": 10, "tp_max": 100},
    {"primitive": "follow_leader", "duration": 1500, "leader": "elect", "heading": "random"},
    {"primitive": "gas_expansion", "duration": 300, "perception_range": 0.67},
]


@pytest.mark.parametrize(
    ("name", "option", "value", "match"),
    [
        ("sequential", "phases", [], "non-empty"),
        ("sequential", "phases", [{"primitive": "aggregation"}], "duration"),
        ("sequential", "phases", [{"primitive": "aggregaton", "duration": 5}], "did you mean"),
        ("sequential", "phases", [{"primitive": "sequential", "duration": 5}], "nested"),
        (
            "sequential",
            "phases",
            [{"primitive": "aggregation", "duration": 5, "tp_max": 0}],
            "tp_max",
        ),
        (
            "sequential",
            "phases",
            [{"primitive": "aggregation", "duration": 5, "stepp": 1}],
            "stepp",
        ),
        ("interleaved", "layers", [{"primitive": "interleaved"}], "nested"),
        ("interleaved", "layers", [{"primitive": "synchronization", "duration": 3}], "duration"),
        (
            "interleaved",
            "layers",
            [{"primitive": "synchronization"}] * 2
            + [{"primitive": "leader_election", "label": "synchronization_2"}],
            "differ",
        ),
    ],
)
def test_invalid_parts_are_rejected_with_their_index(name, option, value, match):
    with pytest.raises(ConfigError, match=match):
        get(name, **{option: value})


def test_sequential_switches_timing_and_primitive_at_boundaries():
    g = random_disc(20, 1.2, rng=topology_rng(1))
    phases = [
        {"primitive": "synchronization", "duration": 200, "tp_max": 20, "t_ref": 3},
        {"primitive": "leader_election", "duration": 300, "tp_max": 60, "t_ref": 8},
    ]
    sim = Simulation(
        g,
        Sequential,
        params=Params(tp_max=1000),
        seed=2,
        sample_every=10,
        options={"phases": phases, "loop": False},
    )
    res = sim.run(600)
    phase = res.series["phase"]
    assert (phase[phase.index < 200] == 0).all() and (phase[phase.index >= 200] == 1).all()
    assert sim.params.tp_max == 60 and sim.params.t_ref == 8  # the last phase's timing
    assert all(a._t_ref == 8 for a in sim.agents)
    assert res.summary["phase_final"] == "leader_election" and res.summary["phases_started"] == 2
    assert res.series["candidates"].dropna().iloc[-1] == 1
    # looped: the first phase comes back after the second
    sim = Simulation(
        g, Sequential, params=Params(), seed=2, sample_every=10, options={"phases": phases}
    )
    res = sim.run(700)
    assert res.series["phase"].loc[500] == 0 and res.summary["cycles_completed"] == 1


@pytest.mark.parametrize("p_loss", [0.0, 0.2])
def test_interleaved_static_layers_do_not_interfere(p_loss):
    g = random_disc(30, 2.0, rng=topology_rng(1))
    layers = [
        {"primitive": "synchronization", "tp_max": 100, "t_ref": 20},
        {"primitive": "leader_election", "t_ref": 10, "tp_max": 100, "label": "election"},
        {"primitive": "size_estimation"},
    ]
    base = Params(t_ref=5, tp_max=200)
    chan = ChannelSpec(p_loss=p_loss)
    sim = Simulation(
        g,
        Interleaved,
        params=base,
        channel=chan,
        seed=7,
        trace=True,
        options={"layers": layers},
    )
    res = sim.run(1200)
    total = 0
    counts = {"initiations": 0, "relays": 0, "broadcasts": 0, "pings_sent": 0, "pings_lost": 0}
    for i, layer in enumerate(layers):
        spec = dict(layer)
        name = spec.pop("primitive")
        spec.pop("label", None)
        alone = Simulation(
            g,
            REGISTRY[name],
            params=Params(**{**base.to_dict(), **spec}),
            channel=chan,
            seed=layer_seed(7, i),
            trace=True,
        ).run(1200)
        mine = sim.primitive.layer_trace(i)
        assert len(mine) > 0
        assert alone.trace.reset_index(drop=True).equals(mine.reset_index(drop=True)), name
        total += len(mine)
        for key in counts:  # each layer counts what the primitive alone counts
            label = layer.get("label", name)
            assert res.summary[f"{label}_{key}"] == alone.summary[key], (name, key)
            counts[key] += alone.summary[key]
    assert len(res.trace) == total
    assert {key: res.summary[key] for key in counts} == counts
    assert counts["relays"] > 0
    assert "election_candidates_final" in res.summary
    assert "synchronization_dphi_max" in res.series.columns


def test_interleaved_moving_layers_share_positions():
    g = random_disc(30, 1.5, rng=topology_rng(3))
    layers = [
        {"primitive": "aggregation", "tp_max": 100, "t_ref": 10},
        {"primitive": "synchronization", "tp_max": 100, "t_ref": 10},
    ]
    sim = Simulation(
        g, Interleaved, params=Params(), seed=1, options={"layers": layers}, sample_every=50
    )
    res = sim.run(1000)
    agg, sync = sim.primitive.layers
    assert agg.channel.space is sim.channel.space is sync.channel.space
    assert res.summary["aggregation_r_rms_final"] == pytest.approx(res.summary["r_rms_final"])
    assert res.summary["r_rms_ratio"] < 0.7
    assert res.summary["synchronization_broadcasts"] > 0


@pytest.mark.slow
def test_fig17_exploration_moves_and_reaggregates():
    ok = 0
    for seed in range(5):
        g = random_disc(50, 2.0, rng=topology_rng(seed))
        res = Simulation(
            g,
            Sequential,
            params=Params(t_ref=5, tp_max=50),
            seed=seed,
            sample_every=50,
            options={"phases": EXPLORATION},
        ).run(5250)
        s, sr = res.summary, res.series
        assert sr["candidates"].loc[1950] == 1, f"seed {seed}: no single leader"
        moved = math.hypot(
            sr["centroid_x"].loc[3500] - sr["centroid_x"].loc[2000],
            sr["centroid_y"].loc[3500] - sr["centroid_y"].loc[2000],
        )
        assert moved > 4.0, f"seed {seed}: moved {moved:.2f} r"
        assert sr["area"].loc[3750] > 2.0 and sr["components"].loc[3750] == 1
        assert s["phases_started"] == 5 and s["phase_final"] == "aggregation"
        ok += bool(s["connected_final"] and s["r_rms_final"] < 0.3)
    assert ok >= 4, f"{ok} of 5 runs re-aggregated"
    assert np.isfinite(s["centroid_shift"])
