"""The channel's random processes: their distribution over time, across links and senders.

A long-run mean can be right while the process is wrong: a Gilbert-Elliott chain kept
per receiver instead of per link loses every ping a receiver hears in a bad spell
together, a chain started in the good state loses nothing at first, delays drawn once
per link never vary. Here ``K`` senders broadcast every 2 steps, all at the same
instants, to ``M`` receivers over one-way links (a complete bipartite digraph), so
every (link, broadcast) pair is one sample, links sharing a receiver and links sharing
a sender are both present, and the trace gives each ping's fate: lost, or its arrival
time (``hear`` or ``busy``).

Standard errors come from the independent units (links, or receivers and senders whose
link sets are disjoint), never from the correlated pings of one link; tolerances are 4
standard errors. Values tuned on seed 1 are stated per test; the tests run on seed 5.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from wospp_des.engine import ChannelSpec, Params, Primitive, Simulation
from wospp_des.engine.faults import apply_faults
from wospp_des.topology.generators import line

K = M = 20  # senders, receivers
PERIOD = 2  # a sender's broadcast period (t_ref = 1, t_activate = 1)
SEED = 5


class Beacons(Primitive):
    """Agents ``0..K-1`` broadcast every 2 steps from t = 2; the others only listen."""

    name = "beacons"

    def setup(self, agent):
        if agent.index < K:
            agent.set_timer(1)
        else:
            agent.deactivate_timer()

    def initiate(self, agent):
        agent.set_timer(PERIOD)

    def relay(self, agent, pings):
        agent.deactivate_timer()


def bipartite(p_loss_of_sender=None) -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_nodes_from(range(K + M))
    for s in range(K):
        for r in range(K, K + M):
            if p_loss_of_sender is None:
                g.add_edge(s, r)
            else:
                g.add_edge(s, r, p_loss=p_loss_of_sender(s))
    return g


def pings(channel: ChannelSpec, broadcasts: int = 500, graph=None, seed: int = SEED):
    """``(lost, delay)``, arrays ``(K, M, broadcasts)``: each ping's loss and delay (NaN if lost)."""
    horizon = PERIOD * (broadcasts + 1) + 20  # room for the last arrivals
    sim = Simulation(
        graph if graph is not None else bipartite(),
        Beacons,
        params=Params(t_ref=1, tp_max=10),
        channel=channel,
        seed=seed,
        trace=True,
        sample_every=horizon,
    )
    tr = sim.run(horizon).trace
    rows = tr[tr.event.isin(["lost", "hear", "busy"]) & (tr.sender.notna())]
    sent = rows.wave_start.to_numpy(dtype=float) + 1.0  # broadcast one step after initiating
    b = ((sent - PERIOD) / PERIOD).astype(int)
    keep = b < broadcasts
    s = rows.sender.to_numpy(dtype=int)[keep]
    r = rows.agent.to_numpy(dtype=int)[keep] - K
    b = b[keep]
    lost = np.zeros((K, M, broadcasts), dtype=bool)
    delay = np.full((K, M, broadcasts), np.nan)
    seen = np.zeros((K, M, broadcasts), dtype=int)
    np.add.at(seen, (s, r, b), 1)
    assert (seen == 1).all(), "every ping has exactly one fate"
    is_lost = (rows.event.to_numpy() == "lost")[keep]
    lost[s, r, b] = is_lost
    arrival = rows.time.to_numpy(dtype=float)[keep]
    delay[s[~is_lost], r[~is_lost], b[~is_lost]] = (arrival - sent[keep])[~is_lost]
    return lost, delay


def shared_covariance(x: np.ndarray, axis: int) -> np.ndarray:
    """Per unit of ``axis`` (0: per sender, 1: per receiver): the covariance of two
    distinct links of that unit at the same broadcast, averaged over link pairs and time.

    ``x`` is ``(K, M, B)``. The units' link sets are disjoint, so under independent
    links the returned values are independent estimates of 0.
    """
    x = x.astype(float)
    if axis == 1:
        x = x.transpose(1, 0, 2)  # (receiver, sender, broadcast)
    k = x.shape[1]
    total = x.sum(axis=1)  # (unit, broadcast)
    pair_mean = ((total**2 - (x**2).sum(axis=1)) / (k * (k - 1))).mean(axis=1)
    mean = x.mean(axis=(1, 2))
    return pair_mean - mean**2


def assert_zero(estimates: np.ndarray, what: str) -> None:
    se = estimates.std(ddof=1) / math.sqrt(estimates.size)
    assert abs(estimates.mean()) < 4 * se, (what, estimates.mean(), se)


def runs_of(seq: np.ndarray, value: bool) -> list[int]:
    """Lengths of the maximal runs of ``value`` in ``seq`` that touch neither end."""
    out, n, i = [], len(seq), 0
    while i < n:
        j = i
        while j < n and seq[j] == value:
            j += 1
        if j > i and i > 0 and j < n:
            out.append(j - i)
        i = j + 1 if j == i else j
    return out


GE = {"p_good_bad": 0.05, "p_bad_good": 0.2}
#: The chain's stationary share of bad steps and its eigenvalue, from the parameters
#: (not from the package's GilbertElliott, so a wrong formula there cannot agree with itself).
PI_B = 0.05 / (0.05 + 0.2)
LAM = 1.0 - 0.05 - 0.2


@pytest.fixture(scope="module")
def ge_pings():
    return pings(ChannelSpec(loss_model="gilbert_elliott", gilbert_elliott=GE))[0]


def test_gilbert_elliott_chains_are_per_link_not_per_receiver_or_sender(ge_pings):
    """Two links into one receiver (or out of one sender) are lost independently at the
    same instant: covariance 0 (seed 1: 0.00017 +- 0.00017 per receiver, 0.00009 +-
    0.00013 per sender; a chain per receiver gives pi_b - pi_b^2 = 0.16)."""
    assert_zero(shared_covariance(ge_pings, axis=1), "links sharing a receiver")
    assert_zero(shared_covariance(ge_pings, axis=0), "links sharing a sender")


def test_gilbert_elliott_loss_is_stationary_from_the_first_ping(ge_pings):
    """A link's chain starts in its stationary distribution: the share lost is pi_b = 0.2
    at the first broadcast (over the 400 links, binomial SE 0.02) and the same in the
    first and last 50 broadcasts (per-link shares, SE across links); seed 1: 0.2125,
    0.192 and 0.195."""
    first = ge_pings[:, :, 0].ravel()
    assert abs(first.mean() - PI_B) < 4 * math.sqrt(PI_B * (1 - PI_B) / first.size)
    for window in (slice(0, 50), slice(-50, None)):
        share = ge_pings[:, :, window].mean(axis=2).ravel()
        se = share.std(ddof=1) / math.sqrt(share.size)
        assert abs(share.mean() - PI_B) < 4 * se, (window, share.mean(), se)


def test_gilbert_elliott_bursts_are_geometric_with_the_chains_means(ge_pings):
    """Seen every 2 steps, the chain is the two-step chain: bursts of lost pings are
    geometric with P(end) = 1 - P2(bad -> bad) = 0.35 (mean 2.857), delivered spells with
    P(end) = P2(good -> bad) = 0.0875 (mean 11.43); seed 1: 2.860 and 11.15 over about 13,800 spells each.
    Checked: the mean, the share of bursts of length 1 and 2, and that every link's mean is
    the same (their spread is what the geometric variance predicts)."""
    lam2 = LAM**2
    for value, q in ((True, 1 - (PI_B + (1 - PI_B) * lam2)), (False, PI_B * (1 - lam2))):
        per_link = [runs_of(ge_pings[s, r], value) for s in range(K) for r in range(M)]
        pooled = np.concatenate([np.asarray(x) for x in per_link])
        sd = math.sqrt(1 - q) / q
        assert abs(pooled.mean() - 1 / q) < 4 * sd / math.sqrt(pooled.size), (value, pooled.mean())
        for length, want in ((1, q), (2, q * (1 - q))):
            got = float((pooled == length).mean())
            assert abs(got - want) < 4 * math.sqrt(want * (1 - want) / pooled.size), (
                value,
                length,
                got,
            )
        means = np.array([np.mean(x) for x in per_link if len(x) >= 5])
        counts = np.array([len(x) for x in per_link if len(x) >= 5])
        z = (means - 1 / q) / (sd / np.sqrt(counts))
        assert 0.6 < z.std() < 1.4, (value, z.std())  # no link runs a chain of its own parameters


def test_bernoulli_losses_are_independent_across_links_and_time():
    """p_loss = 0.3: every link loses 0.3 (per-link shares spread as binomial(500, 0.3):
    their variance ratio is 1 +- 0.07 over 400 links; seed 1: 0.90), no covariance between links of a
    receiver or of a sender, none between a link's successive pings."""
    lost, _ = pings(ChannelSpec(p_loss=0.3))
    share = lost.mean(axis=2).ravel()
    assert abs(share.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / lost.size)
    ratio = share.var(ddof=1) / (0.3 * 0.7 / lost.shape[2])
    assert abs(ratio - 1) < 4 * math.sqrt(2 / (share.size - 1)), ratio  # chi-square SE
    assert_zero(shared_covariance(lost, axis=1), "links sharing a receiver")
    assert_zero(shared_covariance(lost, axis=0), "links sharing a sender")
    lag = (lost[:, :, 1:] & lost[:, :, :-1]).mean(axis=2).ravel() - share**2
    assert_zero(lag, "successive pings of a link")


def test_each_link_loses_with_its_own_p_loss():
    """Per-edge p_loss 0.1 on the links of even senders and 0.5 on odd ones: each
    sender's links lose at its own rate (binomial SE over its 20 x 300 pings)."""
    lost, _ = pings(
        ChannelSpec(), broadcasts=300, graph=bipartite(lambda s: 0.1 if s % 2 == 0 else 0.5)
    )
    for s in range(K):
        want = 0.1 if s % 2 == 0 else 0.5
        got = lost[s].mean()
        assert abs(got - want) < 4 * math.sqrt(want * (1 - want) / lost[s].size), (s, got)


@pytest.mark.parametrize(
    ("delay", "mean", "var", "integer"),
    [
        ({"dist": "uniform_int", "low": 0, "high": 3}, 1.5, (4**2 - 1) / 12, True),
        ({"dist": "uniform", "low": 0.5, "high": 2.5}, 1.5, 2.0**2 / 12, False),
        ({"dist": "exponential", "low": 1.0, "mean": 2.0}, 3.0, 4.0, False),
    ],
)
def test_random_delays_have_their_distribution_per_ping_and_link(delay, mean, var, integer):
    """Each ping's delay is a fresh draw: its mean and variance are the distribution's
    (SE from per-link means, which are independent), each link's delays vary over time
    as much as all delays do, and links of one sender or one receiver are independent."""
    _, d = pings(ChannelSpec(delay=delay), broadcasts=300)
    per_link = d.mean(axis=2).ravel()
    assert abs(per_link.mean() - mean) < 4 * per_link.std(ddof=1) / math.sqrt(per_link.size)
    within = np.nanvar(d, axis=2, ddof=1).ravel()
    assert abs(within.mean() - var) < 0.1 * var, within.mean()
    assert_zero(shared_covariance(d - mean, axis=1), "links sharing a receiver")
    assert_zero(shared_covariance(d - mean, axis=0), "links sharing a sender")
    if integer:
        values, counts = np.unique(d, return_counts=True)
        assert values.tolist() == [0.0, 1.0, 2.0, 3.0]
        share = counts / counts.sum()
        assert np.all(np.abs(share - 0.25) < 4 * math.sqrt(0.25 * 0.75 / counts.sum())), share
    else:
        assert d.min() >= delay["low"] and np.unique(d).size > 0.9 * d.size


@pytest.mark.parametrize(("noise", "sectors"), [(0.3, 0), (0.0, 8)])
def test_angular_noise_and_sectors_per_receiver_sender_and_time(noise, sectors):
    """Bearing errors: N(0, noise^2) per (receiver, sender, time), independent across
    senders heard by one receiver at one time and across times (SE of a normal sample's
    mean and standard deviation); sectors snap the bearing to the nearest of 8 directions."""
    g = line(3)
    sim = Simulation(
        g,
        Beacons,
        params=Params(t_ref=1, tp_max=10),
        channel=ChannelSpec(noise=noise, sectors=sectors),
        seed=SEED,
    )
    sim.run(0)
    ch = sim.channel
    angles = np.linspace(-math.pi, math.pi, 16, endpoint=False) + 0.05
    times = np.arange(400.0)
    err = np.empty((angles.size, times.size))
    for i, a in enumerate(angles):
        x, y = ch.x[0] + 2 * math.cos(a), ch.y[0] + 2 * math.sin(a)
        for j, t in enumerate(times):
            b = ch.bearing(0, (100 + i, None, x, y, None, None), t)
            err[i, j] = math.remainder(b - a, 2 * math.pi)
    if sectors:
        step = 2 * math.pi / sectors
        snapped = np.round(angles / step) * step
        assert np.allclose(
            err[:, 0],
            [math.remainder(s - a, 2 * math.pi) for s, a in zip(snapped, angles, strict=True)],
        )
        assert (np.abs(err) <= step / 2 + 1e-12).all()
        return
    n = err.size
    assert abs(err.mean()) < 4 * noise / math.sqrt(n)
    assert abs(err.std(ddof=1) - noise) < 4 * noise / math.sqrt(2 * (n - 1))
    same_time = np.corrcoef(err)[np.triu_indices(angles.size, 1)]  # senders, over time
    assert abs(same_time.mean()) < 4 / math.sqrt(times.size * same_time.size) + 0.02
    lagged = np.mean([np.corrcoef(e[1:], e[:-1])[0, 1] for e in err])
    assert abs(lagged) < 4 / math.sqrt(n)


def test_fault_lifetimes_are_geometric_with_mean_one_over_the_rate():
    """fail_rate p = 0.01 per agent and step: lifetimes are geometric, mean 1/p = 100,
    P(T <= k) = 1 - (1 - p)^k; 600 independent agents (SE of the mean 4.1). Rejoin
    waits under join_rate q = 0.02 likewise (mean 50)."""
    n, p, q = 600, 0.01, 0.02
    sim = Simulation(line(n), Beacons, params=Params(t_ref=1, tp_max=10), seed=SEED)
    sch = apply_faults(sim, {"fail_rate": p, "join_rate": q})
    sim.run(5000)
    t = sch.table()
    first_fail = t[t.event == "fail"].groupby("agent")["time"].min().to_numpy()
    assert first_fail.size == n
    sd = math.sqrt(1 - p) / p
    assert abs(first_fail.mean() - 1 / p) < 4 * sd / math.sqrt(n), first_fail.mean()
    for k in (25, 100, 250):
        want = 1 - (1 - p) ** k
        got = float((first_fail <= k).mean())
        assert abs(got - want) < 4 * math.sqrt(want * (1 - want) / n), (k, got, want)
    waits = []
    for _agent, rows in t.sort_values("time", kind="stable").groupby("agent"):
        ev, tm = rows.event.tolist(), rows.time.tolist()
        waits += [
            tm[i + 1] - tm[i] for i in range(len(ev) - 1) if ev[i] == "fail" and ev[i + 1] == "join"
        ]
    waits = np.asarray(waits)
    sd = math.sqrt(1 - q) / q
    assert abs(waits.mean() - 1 / q) < 4 * sd / math.sqrt(waits.size), waits.mean()
