"""A batch of vector runs (:func:`run_batch`) gives each run's own result, bit for bit.

Generated batches: 2-4 graphs (directed or not, per-edge loss and delay on some), one
set of params and channel, a seed per run; each run's metric series, agent table,
positions and summary (event counts and re-entries included) must equal those of the
same run alone. A wrong key, a global instead of a local agent index, counts not split
per run or a slice of the wrong agents shows in the timers, the series or the counts.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector.batch import batch_problem, run_batch
from wospp_des.errors import ConfigError
from wospp_des.primitives import LeaderElection, SizeEstimation, Synchronization
from wospp_des.topology.generators import random_disc

from helpers.vector import PRIMITIVES, assert_same_result, channels, graphs, timing

BATCHED = sorted(k for k, (cls, _) in PRIMITIVES.items() if vars(cls).get("vector_batch"))


def _sims(graphs_, seeds, cls, **kw):
    return [
        Simulation(g, cls, seed=s, engine="vector", **kw)
        for g, s in zip(graphs_, seeds, strict=False)
    ]


def test_the_batched_primitives_are_the_expected_ones():
    """Size estimation and synchronization opt in; leader election (run-level state) not."""
    assert {PRIMITIVES[k][0] for k in BATCHED} == {SizeEstimation, Synchronization}


@pytest.mark.slow
@pytest.mark.parametrize("name", BATCHED)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    gs=st.lists(graphs(max_nodes=20), min_size=2, max_size=4),
    p=timing,
    c=channels,
    seeds=st.lists(st.integers(0, 2**40), min_size=4, max_size=4),
    tps=st.lists(st.integers(1, 40), min_size=4, max_size=4),
    horizons=st.lists(st.integers(0, 250), min_size=4, max_size=4),
    every=st.sampled_from([None, 3, 7.5]),
    same_end=st.booleans(),
)
def test_a_batch_gives_each_run_its_own_result(
    name, gs, p, c, seeds, tps, horizons, every, same_end
):
    """Runs of several tp_max, horizons and sampling intervals (but the default, of the
    tp_max of each run) together: each run's own result."""
    cls, options = PRIMITIVES[name]
    floor = p["t_activate"] + p["t_ref"] + 6 if options.get("correct") else 1
    params = [Params(**{**p, "tp_max": max(tp, floor)}) for tp in tps]
    ends = [horizons[0]] * len(gs) if same_end else horizons[: len(gs)]

    def sims():
        return [
            Simulation(
                g,
                cls,
                seed=s,
                engine="vector",
                params=q,
                channel=ChannelSpec(**c),
                sample_every=every,
                options=options,
            )
            for g, s, q in zip(gs, seeds, params, strict=False)
        ]

    alone = [sim.run(end) for sim, end in zip(sims(), ends, strict=True)]
    together = run_batch(sims(), horizons[0] if same_end else ends)
    assert len(together) == len(alone)
    for a, b in zip(alone, together, strict=True):
        assert_same_result(a, b)


def test_runs_of_different_tp_max_end_and_sample_on_their_own_clocks():
    """Figure 9's grid in miniature: tp_max 20, 50 and 90 at '25 tp_max' in one batch."""
    gs = [random_disc(n, 1.0, rng=np.random.default_rng(n)) for n in (12, 30, 45)]
    kw = {"channel": ChannelSpec(p_loss=0.05)}

    def sims():
        return [
            Simulation(
                g, SizeEstimation, seed=i, engine="vector", params=Params(t_ref=5, tp_max=tp), **kw
            )
            for i, (g, tp) in enumerate(zip(gs, (20, 50, 90), strict=True))
        ]

    together = run_batch(sims(), "25 tp_max")
    for sim, b in zip(sims(), together, strict=True):
        assert_same_result(sim.run("25 tp_max"), b)
    assert [r.summary["horizon"] for r in together] == [500, 1250, 2250]
    assert [r.metrics["time"].max() for r in together] == [500, 1250, 2250]


def test_a_batch_of_paper_swarms_matches_the_simpy_engine():
    """Figure 9's swarms (N = 10..60, two seeds each, 25 tp_max, 10 % loss) against SimPy."""
    gs = [random_disc(n, 1.0, rng=np.random.default_rng(s)) for n in (10, 35, 60) for s in (0, 1)]
    seeds = [3, 4, 5, 6, 7, 8]
    kw = {"params": Params(t_ref=5, tp_max=60), "channel": ChannelSpec(p_loss=0.1)}
    together = run_batch(_sims(gs, seeds, SizeEstimation, **kw), "25 tp_max")
    for g, s, b in zip(gs, seeds, together, strict=True):
        a = Simulation(g, SizeEstimation, seed=s, **kw).run("25 tp_max")
        assert_same_result(a, b)
    assert min(r.summary["relays"] for r in together) > 100  # every run did something
    assert len({r.summary["pings_lost"] for r in together}) == len(together)


def test_counts_are_split_per_run():
    """Two copies of one run and a different one: the copies' counts equal, not doubled."""
    g = nx.random_geometric_graph(25, 0.35, seed=2)
    h = nx.cycle_graph(7)
    kw = {"params": Params(t_ref=2, tp_max=20), "channel": ChannelSpec(p_loss=0.2)}
    r1, r2, r3 = run_batch(_sims([g, g, h], [1, 1, 9], SizeEstimation, **kw), 400)
    assert r1.summary == r2.summary
    assert r3.summary["n_agents"] == 7 and r3.summary["relays"] != r1.summary["relays"]
    pd.testing.assert_frame_equal(r1.metrics, r2.metrics)


@pytest.mark.parametrize(
    ("second", "why"),
    [
        ({"params": Params(t_ref=3, tp_max=20)}, "other params"),
        ({"channel": ChannelSpec(p_loss=0.1)}, "another channel"),
        ({"trace": True}, "keeps a trace"),
        ({"options": {"window": 2}}, "other options"),
    ],
)
def test_runs_that_differ_in_more_than_graph_and_seed_are_refused(second, why):
    g = nx.path_graph(5)
    base = {"params": Params(t_ref=2, tp_max=20)}
    sims = [
        Simulation(g, SizeEstimation, seed=0, engine="vector", **base),
        Simulation(g, SizeEstimation, seed=1, engine="vector", **{**base, **second}),
    ]
    assert why in batch_problem(sims)
    with pytest.raises(ConfigError, match=why):
        run_batch(sims, 10)


class _FixedPeriod(SizeEstimation):
    """Batches, but does not declare that tp_max may vary between its runs."""

    vector_batch = True


def test_tp_max_varies_only_where_the_primitive_declares_it():
    g = nx.path_graph(6)
    for cls, problem in ((SizeEstimation, None), (_FixedPeriod, "other params")):
        sims = [
            Simulation(g, cls, seed=0, engine="vector", params=Params(tp_max=tp)) for tp in (20, 30)
        ]
        got = batch_problem(sims)
        assert got is None if problem is None else problem in got


def test_primitives_that_did_not_opt_in_are_refused():
    g = nx.path_graph(5)
    sims = [Simulation(g, LeaderElection, seed=s, engine="vector") for s in (0, 1)]
    assert "vector_batch" in batch_problem(sims)


def test_a_simulation_that_ran_is_refused():
    g = nx.path_graph(5)
    sims = [Simulation(g, Synchronization, seed=s, engine="vector") for s in (0, 1)]
    sims[0].run(10)
    assert "already run" in batch_problem(sims)


def test_primitives_whose_blocks_run_agent_by_agent_are_refused():
    """Their state lives on agent views, not in arrays a run's slice could be taken of."""
    from wospp_des.primitives.swarm_center import SwarmCenter

    cls = type("CentreBatch", (SwarmCenter,), {"vector_batch": True, "vector_agents": True})
    g = nx.random_geometric_graph(8, 0.5, seed=1)
    sims = [Simulation(g, cls, seed=s, engine="vector") for s in (0, 1)]
    assert "agent by agent" in batch_problem(sims)


class _WithSpread(SizeEstimation):
    """A subclass with a sample of its own (both forms): one more metric per sample."""

    vector_batch = True

    def sample(self, sim):
        """The parent's sample and the spread of the estimates."""
        out = super().sample(sim)
        return {**out, "spread": out["n_est_std"] * 2.0}

    def vector_sample(self, vs):
        """Vector form of :meth:`sample`."""
        out = super().vector_sample(vs)
        return {**out, "spread": out["n_est_std"] * 2.0}


def test_a_subclass_with_its_own_sample_is_sampled_by_it_in_a_batch():
    """The parent's all-runs-at-once sample would drop the subclass's metric."""
    gs = [nx.random_geometric_graph(20, 0.4, seed=s) for s in (1, 2, 3)]
    kw = {"params": Params(t_ref=2, tp_max=20)}
    together = run_batch(_sims(gs, [1, 2, 3], _WithSpread, **kw), "5 tp_max")
    for sim, b in zip(_sims(gs, [1, 2, 3], _WithSpread, **kw), together, strict=True):
        assert_same_result(sim.run("5 tp_max"), b)
        assert "spread" in set(b.metrics["metric"])
    alone = Simulation(gs[0], _WithSpread, seed=1, **kw).run("5 tp_max")  # SimPy engine
    assert_same_result(alone, together[0])


def test_a_batch_is_built_by_the_constructor_of_a_single_run():
    """The batch is an array simulation built by the same constructor as a single run
    (not a single run with its constructor skipped): every attribute a single run sets
    when built, a batch has too, and a batch is not a single run. An attribute set only
    by the single run's constructor and forgotten by a hand-made batch fails here."""
    from wospp_des.engine.vector.batch import _Batch
    from wospp_des.engine.vector.core import ArraySimulation
    from wospp_des.engine.vector.simulation import VectorSimulation

    gs = [random_disc(12, 1.0, rng=np.random.default_rng(s)) for s in (1, 2)]
    one = _sims(gs[:1], [3], SizeEstimation)[0]
    batch = _Batch(_sims(gs, [3, 4], SizeEstimation))
    assert isinstance(batch, ArraySimulation) and not isinstance(batch, VectorSimulation)
    own = set(vars(one)) - {"channel_spec", "seed"}  # a single run's inputs
    assert own - set(vars(batch)) == set()
    assert batch.n == sum(g.number_of_nodes() for g in gs)
