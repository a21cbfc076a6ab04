"""Locomotion primitives: option checks, and scientific checks at the paper's parameters.

Measured on this implementation (default ``move_at = "broadcast"``), seeds 0-4, each
seed building its random-disc swarm with ``topology_rng(seed)``; the figure-11 and
figure-14 checks use thresholds measured over many seeds and run on fresh seeds (their
docstrings give the means and standard errors):

* aggregation, figure 11 (N=80, R_s=2, t_ref=10, tp_max=500): R_rms / R_rms(0) after
  2 tp_max 0.60-0.84; R_rms stays below 30 % of its start from 2450-3750 steps on
  (4.9-7.5 tp_max), 0.06-0.16 after 10 tp_max; about 2.3 waves per tp_max. The paper
  shows the swarm nearly aggregated after ~1 tp_max (figure 12), which needs several
  times more waves per tp_max than Algorithm 8 gives here (see the fig11 config).
* aggregation at an object, figure 13 (N=80, R_s=3.34, t_ref=15, tp_max=50, 32 tp_max,
  half the paper's last frame to save time): mean distance to the object 3.4-4.0 r at
  the start, 0.35-0.97 r at the end (within 1 r from 800-1100 steps on); 0.62-1.0 of
  the agents perceive it.
* gradient taxis (N=80, R_s=2, t_ref=10, tp_max=500, Gaussian field of width 3 r with
  its optimum 5 r from the swarm's centre, 4500 steps): the centroid ends 0.56-0.63 r
  from the optimum (the predicted stall radius is 0.63 r), within 1 r from 2750-3750
  steps on.
* follow the leader, figure 14 (N=80, R_s=3.34, t_ref=5, tp_max=50, 40 tp_max): the
  followers keep following (follow_fraction_min 0.9956 on average over seeds 0-39, but
  below 1 in some seeds, down to 0.92); the followers' mean
  distance to the leader is at most 3.6-4.2 r (at the start) and 0.13-1.16 r at the
  end; the centroid travels 8.7-9.9 r while the leader travels 6.67 r.
* gas expansion, figure 15 (N=80, R_s=0.67, t_ref=5, tp_max=50, 1000 steps): hull area
  x31-33 with perception range 0.67 r, connected at r in every sample; with the full
  range (seed 0) the area grows x62 and the swarm ends in 33 components (connected in
  24 % of the samples).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wospp_des.api import topology_rng
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY, Aggregation, FollowLeader, get
from wospp_des.topology import random_disc

SEEDS = range(5)
#: Fresh seeds of the checks whose thresholds were measured on seeds 0-59 (see each docstring).
FRESH = range(1000, 1040)


def run(primitive, n, radius, t_ref, tp_max, horizon, seed, every=50, **options):
    g = random_disc(n, radius, rng=topology_rng(seed))
    sim = Simulation(
        g,
        REGISTRY[primitive],
        params=Params(t_ref=t_ref, tp_max=tp_max),
        seed=seed,
        sample_every=every,
        options=options,
    )
    return sim.run(horizon)


# -- fast checks ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "options", "match"),
    [
        ("aggregation", {"step": 0}, "step"),
        ("aggregation", {"object": [1, "a"]}, "object"),
        ("aggregation_object", {"object": None}, "object"),
        ("aggregation", {"move_at": "later"}, "move_at"),
        ("gradient_taxis", {"field": "cubic"}, "field"),
        ("gradient_taxis", {"jitter": 1.0}, "jitter"),
        ("follow_leader", {"heading": "north"}, "heading"),
        ("follow_leader", {"speed": -1}, "speed"),
        ("gas_expansion", {"perception_range": -0.5}, "perception_range"),
        ("gas_expansion", {"perception": 0.5}, "perception_range"),
    ],
)
def test_invalid_options_are_rejected_by_name(name, options, match):
    with pytest.raises(ConfigError, match=match):
        get(name, **options)


def test_follow_leader_unknown_leader_and_static_graph():
    g = random_disc(10, 1.0, rng=topology_rng(0))
    with pytest.raises(ConfigError, match="no agent"):
        Simulation(g, FollowLeader, options={"leader": 99})
    g2 = g.copy()
    for v in g2:
        del g2.nodes[v]["pos"]
    with pytest.raises(ConfigError, match="position"):
        Simulation(g2, Aggregation)


def test_reduced_perception_range_is_used_for_hearing():
    res = run("gas_expansion", 20, 0.5, 5, 50, 200, 1, perception_range=0.2)
    wide = run("gas_expansion", 20, 0.5, 5, 50, 200, 1)
    assert res.summary["pings_sent"] < wide.summary["pings_sent"]


def test_fixed_and_farthest_leaders():
    res = run("follow_leader", 30, 1.5, 5, 50, 300, 2, leader=4, speed=0.01)
    assert res.summary["leader"] == 4 and res.summary["leaders_final"] == 1
    assert res.summary["leader_travel"] == pytest.approx(0.01 * 300)
    g = random_disc(30, 1.5, rng=topology_rng(2))
    x = np.array([g.nodes[v]["pos"][0] for v in g])
    far = run("follow_leader", 30, 1.5, 5, 50, 100, 2)
    assert far.summary["leader"] == int(np.argmax(x))


def test_elect_runs_algorithm_9_verbatim():
    res = run("follow_leader", 40, 1.5, 10, 100, 1000, 3, leader="elect", speed=0.0)
    assert res.summary["leaders_final"] == 1
    assert res.series["leaders"].iloc[0] == 40


# -- scientific checks ------------------------------------------------------------------------
@pytest.mark.slow
def test_fig11_aggregation_r_rms_falls():
    """Figure 11 (N=80, R_s=2, t_ref=10, tp_max=500, 10 tp_max), 40 fresh seeds 1000-1039.

    Measured over tuning seeds 0-59 (mean ± SE, sd): R_rms(2 tp_max) / R_rms(0) 0.681 ±
    0.013 (sd 0.098); final ratio 0.078 ± 0.003 (sd 0.022); below 30 % from 2904 ± 86
    steps on (sd 665); 21.5 ± 0.26 initiations per run (sd 2.0), about two waves per
    tp_max, because every relay pushes the relaying agent's timer back to tp_max.
    The fresh-seed means must lie within ± 0.07, ± 0.03, ± 500 steps and ± 2.0
    initiations of these (about 3 SE of the difference). Without the Relay block's timer
    reset every agent keeps initiating: ~1500 initiations and R_rms at 7 % of its start
    after 2 tp_max.
    """
    ratios_2tp, finals, times, inits = [], [], [], []
    for seed in FRESH:
        res = run("aggregation", 80, 2.0, 10, 500, "10 tp_max", seed, every=50)
        r = res.series["r_rms"]
        ratios_2tp.append(r.loc[1000] / r.iloc[0])
        finals.append(res.summary["r_rms_ratio"])
        times.append(res.summary["time_to_aggregate"])
        inits.append(res.summary["initiations"])
        assert res.summary["connected_final"], f"seed {seed} split"
    assert not any(math.isnan(t) for t in times), times
    assert abs(np.mean(ratios_2tp) - 0.681) < 0.07, np.mean(ratios_2tp)
    assert abs(np.mean(finals) - 0.078) < 0.03, np.mean(finals)
    assert abs(np.mean(times) - 2904) < 500, np.mean(times)
    assert abs(np.mean(inits) - 21.5) < 2.0, np.mean(inits)


@pytest.mark.slow
def test_fig13_aggregation_at_object_reaches_it():
    finals = []
    for seed in SEEDS:
        res = run("aggregation_object", 80, 3.34, 15, 50, "32 tp_max", seed)
        s = res.summary
        assert s["dist_to_object_initial"] > 3.0
        assert s["dist_to_object_final"] < 1.2, f"seed {seed}: {s['dist_to_object_final']:.2f}"
        assert s["perceive_fraction_final"] >= 0.5
        finals.append(s["dist_to_object_final"])
    assert np.mean(finals) < 0.9, finals


@pytest.mark.slow
def test_gradient_taxis_reaches_the_optimum():
    for seed in SEEDS:
        res = run("gradient_taxis", 80, 2.0, 10, 500, 4500, seed, every=250)
        s = res.summary
        assert s["centroid_to_optimum_final"] < 0.8, f"seed {seed}"
        assert not math.isnan(s["time_to_optimum"]), f"seed {seed}"
        assert s["connected_final"]


@pytest.mark.slow
def test_fig14_followers_stay_with_the_moving_leader():
    """Figure 14 (N=80, R_s=3.34, t_ref=5, tp_max=50, 40 tp_max), 20 fresh seeds 1000-1019.

    The leader moves 2000 / 300 = 6.67 r (configured, not checked). Measured over tuning
    seeds 0-39 (mean ± SE, sd): follow_fraction_min (the worst sample of a run) 0.9956 ±
    0.0025 (sd 0.016; it is below 1 in some seeds, down to 0.92); the centroid moves
    9.57 ± 0.044 r along the heading (sd 0.28: the swarm first gathers at the leader, at
    its front); the followers end 0.25 ± 0.04 r from the leader (sd 0.26), and are
    3.75 ± 0.03 r from it at most (sd 0.21). The fresh-seed means must lie within
    ± 0.015, ± 0.25 r, ± 0.15 r and ± 0.15 r of these (about 3 SE of the difference).
    Stepping inside the Relay block instead of at the broadcast strands part of the
    swarm (follow_fraction_min 0.83 on average, sd 0.30).
    """
    ffmin, travel, final, dmax = [], [], [], []
    for seed in FRESH[:20]:
        res = run("follow_leader", 80, 3.34, 5, 50, "40 tp_max", seed)
        s = res.summary
        d = res.series["leader_dist"]
        assert d.iloc[-1] < d.iloc[0], f"seed {seed}"
        ffmin.append(s["follow_fraction_min"])
        travel.append(s["centroid_travel"])
        final.append(s["leader_dist_final"])
        dmax.append(s["leader_dist_max"])
    assert np.mean(ffmin) > 0.9956 - 0.015, ffmin
    assert abs(np.mean(travel) - 9.57) < 0.25, np.mean(travel)
    assert abs(np.mean(final) - 0.25) < 0.15, np.mean(final)
    assert abs(np.mean(dmax) - 3.75) < 0.15, np.mean(dmax)


@pytest.mark.slow
def test_fig15_gas_expansion_grows_and_stays_connected():
    for seed in SEEDS:
        res = run("gas_expansion", 80, 0.67, 5, 50, 1000, seed, perception_range=0.67)
        s = res.summary
        assert s["area_ratio"] > 20, f"seed {seed}: x{s['area_ratio']:.1f}"
        assert s["connected_fraction"] == 1.0 and s["components_max"] == 1, f"seed {seed}"
    # the contrast: at full perception range the expanded swarm is not connected
    full = run("gas_expansion", 80, 0.67, 5, 50, 1000, 0)
    assert not full.summary["connected_final"]
    assert full.summary["area_ratio"] > 40
