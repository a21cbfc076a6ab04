"""Static primitives: localise object, swarm centre, periphery, hop count.

Fast unit tests check the pure metric functions on hand-built inputs; the scientific
checks (``slow``) run the paper's figure parameters, unscaled, with thresholds chosen
from measured values (quoted in each docstring); the object-localisation check takes
a tolerance around a mean measured over many seeds and runs on fresh seeds.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

import wospp_des as w
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY, HopCount, LocalizeObject, SwarmCenter
from wospp_des.primitives.hop_count import ball_sizes
from wospp_des.primitives.localize_object import object_errors
from wospp_des.primitives.periphery import bin_index
from wospp_des.primitives.spatial import (
    angle_error,
    circular_mean,
    distance_score,
    empty_bins,
    farthest_point_object,
    hull_depth,
    outer_mask,
    periphery_truth,
    precision_recall,
    spearman,
)
from wospp_des.primitives.swarm_center import center_errors
from wospp_des.topology.generators import line

SEEDS = range(5)


# -- pure functions ------------------------------------------------------------------------
def test_circular_mean_wraps_around():
    assert circular_mean([math.radians(350), math.radians(10)]) == pytest.approx(0.0, abs=1e-12)
    assert circular_mean([math.pi / 2] * 3) == pytest.approx(math.pi / 2)
    assert math.isnan(circular_mean([]))
    assert math.isnan(circular_mean([0.0, math.pi]))


def test_angle_error_is_shortest_arc():
    e = angle_error(np.radians([10, 350, 180, -170]), np.radians([350, 10, -180, 170]))
    np.testing.assert_allclose(np.degrees(e), [20, 20, 0, 20], atol=1e-9)


def test_outer_mask_takes_agents_beyond_half_the_radius():
    x = np.array([0.0, 1.0, -1.0, 3.0, -3.0, 0.0])
    y = np.zeros(6)
    assert outer_mask(x, y).tolist() == [False, False, False, True, True, False]


def test_center_errors_of_perfect_and_opposite_estimates():
    x = np.array([0.0, 2.0, -2.0, 0.0, 0.0])
    y = np.array([0.0, 0.0, 0.0, 2.0, -2.0])
    toward = np.array([0.0, math.pi, 0.0, -math.pi / 2, math.pi / 2])
    np.testing.assert_allclose(center_errors(x, y, toward), 0.0, atol=1e-9)
    np.testing.assert_allclose(center_errors(x, y, toward + math.pi), 180.0, atol=1e-9)


def test_object_errors_and_default_object():
    x = np.array([0.0, 1.0, 4.0])
    y = np.array([0.0, 0.0, 0.0])
    obj = farthest_point_object(x, y, 0.5)
    assert obj == pytest.approx((4.5, 0.0))
    err = object_errors(x, y, np.array([0.0, math.pi / 2, 0.0]), obj)
    np.testing.assert_allclose(err, [0.0, 90.0, 0.0], atol=1e-9)


def test_bins_and_distance_score():
    assert bin_index(0.0, 4, 0.0) == 0
    assert bin_index(math.radians(44), 4, 0.0) == 0
    assert bin_index(math.radians(46), 4, 0.0) == 1
    assert bin_index(math.pi, 4, 0.0) == 2
    assert bin_index(-math.pi / 2, 4, 0.0) == 3
    assert bin_index(math.radians(-44), 4, 0.0) == 0
    counts = np.array([[5, 5, 5, 5], [6, 4, 0, 0], [0, 0, 0, 0], [9, 1, 1, 9]])
    assert empty_bins(counts).tolist() == [False, True, True, False]
    s = distance_score(counts)
    assert s[0] == pytest.approx(0.0)
    assert s[1] == pytest.approx(1.0)
    assert math.isnan(s[2])
    assert s[3] == pytest.approx(1.0 - 2.0 / 18.0)  # halves {1,1} vs {9,9}


def test_hull_depth_and_periphery_truth():
    # A 5x5 grid with spacing 1: the border (16 points) is at depth 0, the next ring 1.
    xs, ys = np.meshgrid(np.arange(5.0), np.arange(5.0))
    x, y = xs.ravel(), ys.ravel()
    depth = hull_depth(x, y)
    assert sorted(set(np.round(depth, 9))) == [0.0, 1.0, 2.0]
    assert periphery_truth(x, y, "hull", 0.5).sum() == 16
    assert periphery_truth(x, y, "hull", 1.5).sum() == 24
    ed = periphery_truth(x, y, "empty_disc", alpha=1.0)
    assert ed.sum() == 16 and not ed[12]
    with pytest.raises(ValueError):
        periphery_truth(x, y, "nope")


def test_precision_recall_and_spearman():
    p, r = precision_recall(np.array([1, 1, 0, 0], bool), np.array([1, 0, 1, 0], bool))
    assert (p, r) == (0.5, 0.5)
    p, r = precision_recall(np.zeros(3, bool), np.ones(3, bool))
    assert math.isnan(p) and r == 0.0
    assert spearman([1, 2, 3, 4], [10, 20, 30, 45]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert spearman([1, 2, np.nan, 4, 5], [1, 2, 3, 5, 4]) == pytest.approx(0.8)
    assert math.isnan(spearman([1, 1, 1], [1, 2, 3]))


def test_ball_sizes_on_a_line():
    g = line(6)
    assert ball_sizes(g, list(g.nodes), 2) == {0: 2, 1: 3, 2: 4, 3: 4, 4: 3, 5: 2}
    assert ball_sizes(g, [0, 1, 3, 4], None) == {0: 1, 1: 1, 3: 1, 4: 1}


# -- primitives, small runs ------------------------------------------------------------------
def test_options_are_validated():
    with pytest.raises(ConfigError, match="bins"):
        w.primitives.get("periphery", bins=3)
    with pytest.raises(ConfigError, match="object"):
        w.primitives.get("localize_object", object=[1.0])
    with pytest.raises(ConfigError, match="limit"):
        w.primitives.get("hop_count", limit=0)
    with pytest.raises(ConfigError, match="window"):
        w.primitives.get("size_estimation", window=0)


def test_directional_primitives_need_positions():
    g = nx.path_graph(4)
    for name in ("localize_object", "swarm_center", "periphery"):
        with pytest.raises(ConfigError, match="direction"):
            w.Simulation(g, REGISTRY[name])


def test_one_bit_primitives_send_no_payload():
    g = w.random_disc(20, 1.5, rng=np.random.default_rng(2))
    for name in ("swarm_center", "periphery", "localize_object"):
        sim = w.Simulation(g, REGISTRY[name], params=w.Params(tp_max=100), seed=2)
        res = sim.run(300)
        assert res.summary["relays"] > 0
        assert all(a.payload is None for a in sim.agents)


def test_swarm_center_averages_across_the_180_degree_cut():
    # Agent 0 hears agents 1 and 2 only, at bearings of about +174 and -174 degrees:
    # the mean of the directions is west (180 degrees), not east (their numbers' mean).
    g = nx.Graph([(0, 1), (0, 2), (1, 2)])
    nx.set_node_attributes(g, {0: (0.0, 0.0), 1: (-1.0, 0.1), 2: (-1.0, -0.1)}, "pos")
    res = w.Simulation(g, SwarmCenter, params=w.Params(t_ref=2, tp_max=50), seed=1).run(2000)
    row = res.agents[res.agents["agent"] == 0].iloc[0]
    assert row["n_pings"] > 20
    assert abs(math.remainder(row["estimate"] - math.pi, 2 * math.pi)) < 0.1


def test_localize_object_only_sensing_agents_initiate():
    g = w.random_disc(40, 2.5, rng=np.random.default_rng(4))
    res = w.Simulation(g, LocalizeObject, params=w.Params(tp_max=200), seed=4, trace=True).run(600)
    tr = res.trace
    senses = dict(zip(res.agents["agent"], res.agents["senses"], strict=True))
    broadcast_waves = set(tr.loc[tr["event"] == "broadcast", "wave_initiator"].dropna())
    assert broadcast_waves and all(senses[a] for a in broadcast_waves)
    silent = tr.loc[tr["event"] == "silent", "agent"]
    assert len(silent) and not any(senses[a] for a in silent)


def test_sector_quantisation_changes_estimates_but_keeps_them_sane():
    g = w.random_disc(60, 2.5, rng=np.random.default_rng(1))
    out = {}
    for k in (0, 4):
        sim = w.Simulation(
            g,
            SwarmCenter,
            params=w.Params(tp_max=500),
            seed=1,
            channel=w.ChannelSpec(sectors=k),
        )
        out[k] = sim.run("4 tp_max")
    est4 = out[4].agents["estimate"].to_numpy()
    assert not np.allclose(out[0].agents["estimate"].to_numpy(), est4)
    assert out[4].summary["center_err_median_deg"] < 60


def test_hop_limited_wave_reaches_exactly_the_agents_within_the_limit():
    """A wave from node 0 of a line with limit L is heard by nodes 1..L only."""
    for limit in (1, 3, 5):
        g = line(12)
        sim = w.Simulation(
            g,
            HopCount,
            params=w.Params(t_ref=3, tp_max=400),
            seed=0,
            trace=True,
            options={"limit": limit, "source": 0},
        )
        res = sim.run(399)
        tr = res.trace
        first = tr[(tr["event"] == "initiate") & (tr["agent"] == 0)]["time"].min()
        wave = tr[(tr["wave_initiator"] == 0) & (tr["wave_start"] == first)]
        heard = sorted(set(wave.loc[wave["event"] == "relay", "agent"]))
        assert heard == list(range(1, limit + 1))
        hops = dict(zip(res.agents["agent"], res.agents["hops"], strict=True))
        assert [hops[i] for i in range(1, limit + 1)] == list(range(1, limit + 1))
        assert all(hops[i] is None or math.isnan(hops[i]) for i in range(limit + 1, 12))
        assert res.summary["hops_exact_frac"] == 1.0


def test_hop_count_local_size_estimate_tracks_the_hop_ball():
    """Every agent initiating, limit 2: the local estimate is near the 2-hop ball size.

    Measured (seeds 3-5): deviation -0.06 to -0.07 with limit 2, against -0.22 to -0.27
    without a limit (local waves collide less than swarm-wide ones).
    """
    g = w.random_disc(60, 3.0, rng=np.random.default_rng(3))
    dev = {}
    for limit in (2, None):
        res = w.Simulation(
            g, HopCount, params=w.Params(tp_max=2000), seed=3, options={"limit": limit}
        ).run("10 tp_max")
        dev[limit] = res.summary["local_est_dev"]
        assert res.summary["local_true_mean"] > 5
    assert -0.15 < dev[2] < 0.0
    assert dev[None] < dev[2]


# -- scientific checks ---------------------------------------------------------------------
@pytest.mark.slow
def test_swarm_center_figure7():
    """Figure 7 (N=100, R_s=3.34, t_ref=5, tp_max=2500, 4 tp_max; unscaled).

    Median angular error of the outer agents' centre estimates, per seed; measured
    over seeds 0-9: 16.0-28.4 deg, median of medians 19.2 deg (initially ~80 deg).
    """
    med = []
    for seed in SEEDS:
        res = w.simulate(
            "swarm_center",
            n=100,
            radius=3.34,
            t_ref=5,
            tp_max=2500,
            seed=seed,
            horizon="4 tp_max",
        )
        assert res.summary["informed_frac"] == 1.0
        med.append(res.summary["center_err_median_deg"])
        first = res.metrics[res.metrics["metric"] == "center_err_median_deg"]["value"].iloc[0]
        assert first > 45  # random initial estimates
    assert max(med) < 35.0
    assert float(np.median(med)) < 25.0


@pytest.mark.slow
def test_localize_object_figure6():
    """Figure 6 (N=100, R_s=3.34, t_ref=5, tp_max=2500; unscaled), after 1 tp_max.

    Median angular error of the non-sensing agents, per seed. Measured over tuning
    seeds 0-59 and 100-199: 25.1 ± 0.45 deg (mean ± SE; sd 5.7, seeds range from 12 to
    56 deg, so no bound on a single seed holds); unchanged at 4 tp_max (converged in one
    tp_max). The mean over 100 fresh seeds 1000-1099 must lie within ± 3 deg of it
    (about 3.5 SE of the difference). If the agents that do not sense the object
    initiate too, the waves come from everywhere and the error is about 64 deg.
    """
    med = []
    for seed in range(1000, 1100):
        res = w.simulate(
            "localize_object",
            n=100,
            radius=3.34,
            t_ref=5,
            tp_max=2500,
            seed=seed,
            horizon="1 tp_max",
        )
        assert res.summary["n_sensing"] >= 1
        assert res.summary["informed_frac"] == 1.0
        med.append(res.summary["angle_err_median_deg"])
    assert abs(float(np.mean(med)) - 25.1) < 3.0, f"mean median error {np.mean(med):.1f} deg"


def _mcc(pred: np.ndarray, truth: np.ndarray) -> float:
    """Matthews correlation of two boolean arrays (0 when a margin is empty)."""
    p, t = np.asarray(pred, bool), np.asarray(truth, bool)
    tp, tn = float((p & t).sum()), float((~p & ~t).sum())
    fp, fn = float((p & ~t).sum()), float((~p & t).sum())
    den = math.sqrt((tp + fp) * (tp + fn) * (tn + fp) * (tn + fn))
    return (tp * tn - fp * fn) / den if den > 0 else 0.0


def test_mcc_of_a_constant_classifier_is_zero():
    truth = np.array([True, True, False, True, False])
    assert _mcc(np.ones(5, bool), truth) == 0.0
    assert _mcc(truth, truth) == pytest.approx(1.0)
    assert _mcc(~truth, truth) == pytest.approx(-1.0)


@pytest.mark.slow
def test_periphery_figure10():
    """Figure 10 (N=100, R_s=4, t_ref=5, tp_max=2500), 3 tp_max instead of 10.

    Algorithm 7 is compared with the base rate, not only through precision and recall:
    58 % of the agents are truly peripheral (hull depth < 1 r), so calling every agent
    peripheral already gets precision 0.58 and recall 1, but MCC 0. Measured over
    ``simulate`` seeds 0-29: MCC 0.151 ± 0.115 (mean ± sd; SE 0.021), base rate
    0.583 ± 0.039, ``distance_spearman`` 0.50 ± 0.12 (SE 0.022; lowest seed 0.16, so a
    per-seed minimum is no test). Checked on fresh seeds 200-211: each mean within three
    standard errors of the difference of means, ``3 sd sqrt(1/12 + 1/30)`` (MCC 0.033 to
    0.269, rho above 0.38); the constant classifier's MCC 0 is outside.
    """
    mcc, rho, base = [], [], []
    for seed in range(200, 212):
        res = w.simulate(
            "periphery",
            n=100,
            radius=4.0,
            t_ref=5,
            tp_max=2500,
            seed=seed,
            horizon="3 tp_max",
        )
        a = res.agents
        mcc.append(_mcc(a["periphery"].to_numpy(bool), a["periphery_true"].to_numpy(bool)))
        rho.append(res.summary["distance_spearman"])
        base.append(float(a["periphery_true"].mean()))
    tol = 3 * math.sqrt(1 / 12 + 1 / 30)
    assert abs(float(np.mean(mcc)) - 0.151) < tol * 0.115
    assert abs(float(np.mean(rho)) - 0.501) < tol * 0.118
    assert abs(float(np.mean(base)) - 0.583) < tol * 0.039
