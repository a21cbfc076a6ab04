"""The vector engine's traces obey the model's rules, checked on the rules themselves.

These tests do not compare the vector engine with the SimPy engine: they read its
trace and check what the model says must hold, so a mistake the two engines would
share, or one in the vector engine alone, fails here with the event that breaks the
rule. On small random swarms under size estimation (many waves, many collisions):

* an agent is deaf exactly from its Initiate or Relay until ``t_ref`` after its
  broadcast: a ``hear`` inside that window, a ``busy`` ping outside it, or an
  ``inactive`` that is not ``t_ref`` after the broadcast is an error;
* every broadcast is one ``t_activate`` after the agent's Initiate or Relay;
* every ``hear`` is of a neighbour that broadcast one link delay earlier;
* on a lossy channel, pings are lost independently, each with ``p_loss``.
"""

from __future__ import annotations

import bisect

import pytest

from wospp_des.testing import assert_hears_follow_broadcasts, run_traced
from wospp_des.testing.graphs import random_disc_graph

CASES = [(20, 1.6, 1, 2), (30, 2.0, 3, 5), (25, 1.5, 0, 7), (40, 2.5, 5, 11)]


def _runs():
    for n, radius, t_ref, seed in CASES:
        g = random_disc_graph(n, radius, seed=seed)
        res = run_traced(
            g, "size_estimation", 400, t_ref=t_ref, tp_max=25, seed=seed, engine="vector"
        )
        yield g, t_ref, res.trace


@pytest.fixture(scope="module")
def vector_runs():
    return list(_runs())


def _deaf_windows(rows, t_activate: float, t_ref: float):
    """Per agent: ``(start, broadcast, end)`` of each busy spell, checking its timing."""
    spells, start, bc = [], None, None
    for t, ev in rows:
        if ev in ("initiate", "relay") and start is None:
            start = t
        elif ev == "broadcast":
            assert start is not None and t == start + t_activate, ("broadcast", t, start)
            bc = t
        elif ev == "inactive":
            assert bc is not None and t == bc + t_ref, ("inactive", t, bc)
            spells.append((start, bc, t))
            start = bc = None
    if start is not None:
        spells.append((start, bc, float("inf")))
    return spells


def test_agents_are_deaf_exactly_from_activation_to_t_ref_after_broadcasting(vector_runs):
    checked = {"hear": 0, "busy": 0}
    for _g, t_ref, trace in vector_runs:
        for agent, frame in trace.groupby("agent", sort=False, observed=True):
            times = frame["time"].tolist()
            rows = list(zip(times, frame["event"].astype(str).tolist(), strict=True))
            spells = _deaf_windows(rows, 1.0, t_ref)
            starts = [s for s, _, _ in spells]
            for t, ev in rows:
                if ev not in checked:
                    continue
                i = bisect.bisect_right(starts, t) - 1
                inside = i >= 0 and spells[i][0] <= t < spells[i][2]
                if ev == "hear":
                    # heard at the instant a spell starts (the pings that start it) or outside one
                    assert not inside or t == spells[i][0], f"agent {agent} heard at {t} while deaf"
                else:
                    assert inside, f"agent {agent}: a ping at {t} was refused, but it was not deaf"
                checked[ev] += 1
    assert min(checked.values()) > 1000, checked


def test_every_hear_is_of_a_neighbour_that_broadcast_then(vector_runs):
    for g, _t_ref, trace in vector_runs:
        assert_hears_follow_broadcasts(trace, g)


def test_vector_losses_are_independent_pings_at_p_loss():
    """p_loss = 0.3 on the vector engine: every ping of every broadcast has one fate in
    the trace, lost with probability 0.3 (binomial SE over all pings), and two pings of
    one broadcast are lost together with probability 0.09 (a loss drawn once per
    broadcast gives 0.3); SE from the per-broadcast pair counts. Seed 8 (not the one
    tested): 0.297 over 50,929 pings and 0.0876 +- 0.0015."""
    g = random_disc_graph(40, 2.0, seed=3)
    res = run_traced(
        g, "size_estimation", 600, t_ref=3, tp_max=25, p_loss=0.3, seed=3, engine="vector"
    )
    tr = res.trace
    fates = tr[tr["event"].isin(["lost", "hear", "busy"])]
    sent = tr[tr["event"] == "broadcast"]
    degree = dict(g.degree())
    assert len(fates) == sum(degree[a] for a in sent["agent"])  # one fate per ping (delay 0)
    lost = (fates["event"] == "lost").to_numpy()
    p = 0.3
    assert abs(lost.mean() - p) < 4 * (p * (1 - p) / lost.size) ** 0.5, lost.mean()
    per = (
        fates.assign(lost=lost)
        .groupby(["sender", "time"], observed=True)["lost"]
        .agg(["sum", "count"])
    )
    per = per[per["count"] >= 2]
    both = (per["sum"] * (per["sum"] - 1) / (per["count"] * (per["count"] - 1))).to_numpy()
    se = both.std(ddof=1) / both.size**0.5
    assert abs(both.mean() - p * p) < 4 * se, (both.mean(), se)
