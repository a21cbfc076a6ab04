"""Gilbert-Elliott (bursty) loss on the vector engine: the SimPy engine's results bit for
bit, from the one chain rule both read (:mod:`wospp_des.engine.bursts`).

A link's chain starts stationary, is advanced lazily by one keyed draw on the k-step
transition when a ping uses it, and loses the ping with its state's probability, on top
of the Bernoulli losses; a batch refuses it (each run keys its own chains).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine import rng as keyed
from wospp_des.engine.bursts import BurstArrays, BurstChains
from wospp_des.engine.channel import ChannelSpec, GilbertElliott
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector.batch import batch_problem

from helpers.vector import PRIMITIVES, assert_same_result, graphs, timing

chains = st.fixed_dictionaries(
    {
        "p_good_bad": st.sampled_from([0.02, 0.2, 0.7]),
        "p_bad_good": st.sampled_from([0.05, 0.5, 1.0]),
        "loss_good": st.sampled_from([0.0, 0.1]),
        "loss_bad": st.sampled_from([1.0, 0.6]),
    }
)


@pytest.mark.parametrize("name", ["synchronization", "leader_election", "size_estimation"])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    g=graphs(max_nodes=20),
    p=timing,
    ge=chains,
    p_loss=st.sampled_from([0.0, 0.3]),
    delay=st.integers(0, 2),
    seed=st.integers(0, 2**40),
    trace=st.booleans(),
)
def test_bursty_loss_matches_simpy(name, g, p, ge, p_loss, delay, seed, trace):
    cls, options = PRIMITIVES[name]
    channel = ChannelSpec(
        loss_model="gilbert_elliott", gilbert_elliott=ge, p_loss=p_loss, delay=delay
    )
    kw = {
        "params": Params(**p),
        "channel": channel,
        "seed": seed,
        "trace": trace,
        "sample_every": max(1, p["tp_max"] // 4),
        "options": options,
    }
    a = Simulation(g, cls, **kw).run(250)
    b = Simulation(g, cls, engine="vector", **kw).run(250)
    assert_same_result(a, b)


def test_the_two_forms_of_the_chains_lose_the_same_pings():
    model = GilbertElliott(p_good_bad=0.3, p_bad_good=0.4, loss_good=0.1, loss_bad=0.9)
    key = keyed.Keys(11).burst
    g = nx.gnp_random_graph(12, 0.4, seed=2, directed=True)
    indptr = np.zeros(13, dtype=np.int64)
    np.cumsum([len(g.succ[v]) for v in range(12)], out=indptr[1:])
    indices = np.array([u for v in range(12) for u in g.succ[v]], dtype=np.int64)
    scalar, arrays = BurstChains(model, key, 12), BurstArrays(model, key, indices.size)
    rng = np.random.default_rng(0)
    lost_any = 0
    for t in sorted(rng.choice(200, 40, replace=False).tolist()):
        senders = np.sort(rng.choice(12, 4, replace=False))
        want = [x for s in senders.tolist() for x in scalar.lost(s, t, list(g.succ[s]))]
        eidx = np.concatenate([np.arange(indptr[s], indptr[s + 1]) for s in senders])
        snd = np.repeat(senders, indptr[senders + 1] - indptr[senders])
        got = arrays.lost(t, snd, indices[eidx], eidx)
        assert got.tolist() == want
        lost_any += sum(want)
    assert lost_any > 0  # the chains lose some pings (and keep others: compared above)


def test_a_batch_refuses_bursty_links():
    ch = ChannelSpec(
        loss_model="gilbert_elliott", gilbert_elliott={"p_good_bad": 0.1, "p_bad_good": 0.5}
    )
    sims = [
        Simulation(
            nx.cycle_graph(5), PRIMITIVES["size_estimation"][0], channel=ch, seed=s, engine="vector"
        )
        for s in range(2)
    ]
    assert "Gilbert-Elliott" in (batch_problem(sims) or "")
