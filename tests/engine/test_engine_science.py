"""Scientific checks of the three engine primitives at the paper's parameters.

Every threshold is a tolerance around a value measured on this implementation (default
expiry rule "defer") over many *tuning* seeds, with its standard error (SE) stated;
the checks run on *fresh* seeds (1000 and up), never the tuning seeds. The tolerances
are about three standard errors of the difference between the fresh-seed mean and the
tuning mean, so a correct model passes and a mutant model (``tests/mutants.py``) that
moves the mean by more than that fails.

For the record (independent implementation of the paper's model, figure-8 swarm):
N_est 30.9 ± 0.9 over swarms; the paper reports ≈ 34.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import wospp_des as w
from wospp_des.api import topology_rng
from wospp_des.metrics import hop_diameter
from wospp_des.topology import random_disc

pytestmark = pytest.mark.slow

FRESH = range(1000, 1040)


def test_synchronisation_reaches_and_keeps_sync():
    """Figure 5 (N=15, R_s=1.67, t_ref=20, tp_max=100, 10 tp_max), 40 fresh seeds 1000-1039.

    Theory, per seed: the first wave resets every agent within the initiator's
    eccentricity (at most the hop diameter D) of the first initiation, and then the
    timers lie within D + 1 steps, so Δφ_max is at the threshold 2π(D + 1)/tp_max at
    most D steps after the first initiation (and never again above it). Measured,
    over the swarms: the final Δφ_max is 0.268 ± 0.0095 rad (mean ± SE; sd 0.074)
    over tuning seeds 0-59 (the paper: ≈ 0.25); the check takes the fresh-seed mean
    within ± 0.045 rad of it (about 3 SE of the difference).
    """
    finals = []
    for seed in FRESH:
        g = random_disc(15, 1.67, rng=topology_rng(seed))
        diameter = hop_diameter(g)
        res = w.simulate(
            "synchronization",
            graph=g,
            t_ref=20,
            tp_max=100,
            seed=seed,
            horizon="10 tp_max",
            sample_every=1,
            trace=True,
        )
        first = res.trace.loc[res.trace["event"] == "initiate", "time"].min()
        t_sync = res.summary["time_to_sync"]
        assert not math.isnan(t_sync), f"seed {seed} never synchronised"
        assert t_sync <= first + diameter, f"seed {seed}: the first wave did not synchronise"
        finals.append(res.summary["dphi_max_final"])
    mean = float(np.mean(finals))
    assert abs(mean - 0.268) < 0.045, f"mean final Δφ_max {mean:.3f} rad, measured 0.268"


def test_leader_election_ends_with_one_candidate():
    """Figure 4 (N=200, R_s=6, t_ref=10, tp_max=100, 10 tp_max), 40 fresh seeds 1000-1039.

    Every seed ends with exactly one candidate. Measured over tuning seeds 0-59 (mean ±
    SE): one candidate left from 72.0 ± 5.7 steps on (sd 44), and 31.75 ± 0.45
    initiations per run (sd 3.5): the candidates' first rounds, then the leader, which
    keeps initiating with fresh timers (one per (tp_max + 1)/2 steps on average). The
    fresh-seed means must lie within ± 25 steps and ± 2.0 initiations of these.
    """
    times, inits = [], []
    for seed in FRESH:
        res = w.simulate(
            "leader_election", n=200, radius=6, t_ref=10, tp_max=100, seed=seed, horizon="10 tp_max"
        )
        assert res.summary["candidates_final"] == 1, f"seed {seed}"
        times.append(res.summary["time_to_one_leader"])
        inits.append(res.summary["initiations"])
    assert abs(np.mean(times) - 72.0) < 25, f"time to one leader {np.mean(times):.1f}, measured 72"
    assert abs(np.mean(inits) - 31.75) < 2.0, f"initiations {np.mean(inits):.2f}, measured 31.75"


def test_size_estimation_converges_below_n():
    """Figure 8 (N=50, R_s=3.34, t_ref=5, tp_max=1000, 20 tp_max).

    Most of the spread of N_est is from swarm to swarm (sd 1.16 over swarms 0-59, mean
    30.82 ± 0.15), so the sharp check runs many seeds on *one* swarm (the one of
    topology seed 0): over tuning simulation seeds 0-99, N_est 31.455 ± 0.037 (mean ±
    SE; sd 0.37). The 40 fresh seeds 1000-1039 must give a mean within ± 0.2 of it
    (about 2.7 SE of the difference). That separates the paper's model from a
    refractory period one step shorter (31.88 on the same seeds) or longer (30.70),
    from timers that fire before pings are heard at one instant (29.66), and from an
    agent counting its own waves (32.40). The second check: ten fresh swarms
    (seeds 1000-1009) give a mean within ± 1.3 of 30.82 (about 3 SE), well below N.
    """
    g = random_disc(50, 3.34, rng=topology_rng(0))
    est = []
    for seed in FRESH:
        res = w.simulate(
            "size_estimation", graph=g, t_ref=5, tp_max=1000, seed=seed, horizon="20 tp_max"
        )
        est.append(res.summary["n_est_mean"])
    mean = float(np.mean(est))
    assert abs(mean - 31.455) < 0.2, f"N_est {mean:.3f} on swarm 0, measured 31.455 ± 0.037"
    swarms = [
        w.simulate(
            "size_estimation", n=50, radius=3.34, t_ref=5, tp_max=1000, seed=s, horizon="20 tp_max"
        ).summary["n_est_mean"]
        for s in FRESH[:10]
    ]
    assert abs(np.mean(swarms) - 30.82) < 1.3, f"N_est over swarms {np.mean(swarms):.2f}"
    assert max(swarms) < 50
