"""Faults on the vector engine give the SimPy engine's runs, bit for bit.

Generated graphs (directed or not, per-edge loss and delay on some), timings, channels
and seeds, one fault kind at a time (``absent``, ``fail_at``, ``join_at``,
``fail_rate``, ``join_rate``, and all together): the metric series, agent table and
summary of both engines must be equal, and so must the fault logs (who failed and
joined, when, why). A failed agent that still hears or sends, a timer left running, a
joining agent not set up afresh, a change applied after the instant's deliveries
instead of before, or another draw for a choice or a lifetime shows in the series,
the counts or the log.
"""

from __future__ import annotations

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.faults import Faults
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector.membership import VectorFaults
from wospp_des.errors import ConfigError
from wospp_des.primitives import LeaderElection, SizeEstimation, Synchronization

from helpers.vector import assert_same_result, channels, graphs, timing

KINDS = {
    "absent": lambda t: {"absent": {"fraction": 0.3}},
    "fail_at": lambda t: {"fail_at": [{"time": t, "fraction": 0.4}, {"time": 2 * t, "count": 1}]},
    "join_at": lambda t: {
        "absent": {"fraction": 0.5},
        "join_at": {"time": t, "fraction": 0.5},
    },
    "fail_rate": lambda t: {"fail_rate": 0.01},
    "join_rate": lambda t: {"fail_at": {"time": 1, "fraction": 0.6}, "join_rate": 0.02},
    "all": lambda t: {
        "absent": {"count": 1},
        "fail_at": {"time": t, "fraction": 0.2},
        "join_at": {"time": 2 * t, "fraction": 1.0},
        "fail_rate": 0.005,
        "join_rate": 0.01,
    },
}
PRIMS = {"size_estimation": SizeEstimation, "synchronization": Synchronization}


def _both(g, cls, p, c, seed, spec, horizon):
    out = []
    for engine in ("simpy", "vector"):
        sim = Simulation(
            g, cls, params=Params(**p), channel=ChannelSpec(**c), seed=seed, engine=engine
        )
        sched = spec.apply(sim) if engine == "simpy" else VectorFaults(sim, spec)
        try:
            out.append((sim.run(horizon), sched.table()))
        except ZeroDivisionError:
            # size estimation's summary with every agent failed (on either engine)
            out.append((ZeroDivisionError, None))
    return out


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("name", sorted(PRIMS))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    g=graphs(max_nodes=16),
    p=timing,
    c=channels,
    seed=st.integers(0, 2**40),
    at=st.integers(0, 60),
    horizon=st.integers(0, 250),
)
def test_faults_give_the_simpy_runs(kind, name, g, p, c, seed, at, horizon):
    spec = Faults.from_dict(KINDS[kind](at))
    (a, la), (b, lb) = _both(g, PRIMS[name], p, c, seed, spec, horizon)
    if a is ZeroDivisionError or b is ZeroDivisionError:
        assert a is b
        return
    assert_same_result(a, b)
    pd.testing.assert_frame_equal(la, lb, check_dtype=False)  # times: int or float


def test_leader_election_leaves_and_joins_alike():
    """Leader election counts candidates in its ``leave``: the same on both engines."""
    import networkx as nx

    g = nx.random_geometric_graph(30, 0.35, seed=2)
    spec = Faults.from_dict({"fail_at": {"time": 40, "fraction": 0.3}, "join_rate": 0.01})
    (a, la), (b, lb) = _both(g, LeaderElection, {"tp_max": 30}, {}, 3, spec, 400)
    assert len(la) > 5  # agents failed and joined
    assert_same_result(a, b)
    pd.testing.assert_frame_equal(la, lb, check_dtype=False)  # times: int or float


def test_what_the_vector_engine_cannot_do_with_faults_is_refused():
    import networkx as nx

    g = nx.path_graph(5)
    sim = Simulation(g, SizeEstimation, engine="vector", trace=True)
    with pytest.raises(ConfigError, match="trace"):
        VectorFaults(sim, Faults.from_dict({"fail_rate": 0.1}))
    sim = Simulation(g, SizeEstimation, params=Params(tp_max=5), engine="vector")
    with pytest.raises(ConfigError, match="whole number"):
        VectorFaults(sim, Faults.from_dict({"fail_at": {"time": "0.5 tp_max", "count": 1}}))


@pytest.mark.slow
def test_a_config_with_faults_runs_the_same_on_the_vector_engine(tmp_path):
    """Through validation and the runner: the rows and series of both engines agree,
    and a trace with faults is refused at validation, naming the section."""
    from wospp_des.experiment.runner import run_experiment
    from wospp_des.experiment.validate import parse_config

    text = (
        '[experiment]\nname = "faulty"\nseeds = 2\nhorizon = "6 tp_max"\n'
        '[primitive]\nname = "size_estimation"\n[params]\ntp_max = 50\nt_ref = 3\n'
        '[topology]\nkind = "random_disc"\nn = 40\nradius = 2.5\n'
        '[faults]\nfail_at = {time = "2 tp_max", fraction = 0.3}\njoin_rate = 0.002\n'
    )
    tables = {}
    for engine in ("simpy", "vector"):
        out = tmp_path / engine
        run_experiment(parse_config(text, engine=engine), out, progress=False)
        runs = pd.read_parquet(out / "runs.parquet").sort_values("run_id", ignore_index=True)
        assert set(runs["engine"]) == {engine} and set(runs["status"]) == {"ok"}
        metrics = pd.read_parquet(out / "metrics.parquet")
        tables[engine] = (
            runs.drop(columns=[c for c in ("wall_s", "engine", "experiment.engine") if c in runs]),
            metrics.sort_values(["run_id", "time", "metric"], ignore_index=True),
        )
    pd.testing.assert_frame_equal(tables["simpy"][0], tables["vector"][0])
    pd.testing.assert_frame_equal(tables["simpy"][1], tables["vector"][1])
    traced = text.replace(
        'horizon = "6 tp_max"\n', 'horizon = "6 tp_max"\n[output]\ntraces = true\n'
    )
    with pytest.raises(ConfigError, match="trace of a run with faults"):
        parse_config(traced, engine="vector")
