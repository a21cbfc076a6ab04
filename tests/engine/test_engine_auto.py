"""``engine = "auto"``: the vector engine where it models the inputs and the swarm is
large enough, else the SimPy engine; the runs table records the engine each run used."""

from __future__ import annotations

import networkx as nx
import pandas as pd
import pytest

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.engines import AUTO_MIN_AGENTS, choose_engine
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector import VectorSimulation
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import parse_config
from wospp_des.primitives import HopCount, SizeEstimation

from helpers.vector import assert_same_result


def test_auto_picks_the_vector_engine_for_large_supported_swarms():
    big = nx.cycle_graph(AUTO_MIN_AGENTS["vector form"])
    small = nx.cycle_graph(AUTO_MIN_AGENTS["vector form"] - 1)
    assert choose_engine(big, SizeEstimation, None, None) == "vector"
    assert choose_engine(small, SizeEstimation, None, None) == "simpy"
    assert choose_engine(big, HopCount, None, None) == "simpy"  # payloads: SimPy only
    continuous = ChannelSpec(delay={"dist": "exponential", "mean": 1.0})
    assert choose_engine(big, SizeEstimation, None, continuous) == "simpy"
    assert isinstance(Simulation(big, SizeEstimation, engine="auto"), VectorSimulation)
    assert type(Simulation(small, SizeEstimation, engine="auto")) is Simulation


def test_auto_gives_the_results_of_either_engine():
    g = nx.cycle_graph(AUTO_MIN_AGENTS["vector form"])
    kw = {"seed": 2, "options": {"window": 2}}
    a = Simulation(g, SizeEstimation, **kw).run(3000)
    b = Simulation(g, SizeEstimation, engine="auto", **kw).run(3000)
    assert_same_result(a, b)


def test_the_runs_table_records_the_engine_auto_chose(tmp_path):
    n = AUTO_MIN_AGENTS["vector form"]
    text = (
        '[experiment]\nname = "auto"\nseeds = 1\nhorizon = 300\nengine = "auto"\n'
        '[primitive]\nname = "size_estimation"\n[params]\ntp_max = 100\n'
        '[topology]\nkind = "ring"\nn = 10\n'
        f'[sweep]\n"topology.n" = [10, {n}]\n'
    )
    run_experiment(parse_config(text), tmp_path / "out", batch=False)
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet").sort_values("topology.n")
    assert runs["engine"].tolist() == ["simpy", "vector"]
    assert set(runs["experiment.engine"]) == {"auto"}


@pytest.mark.slow
def test_a_sweep_of_small_swarms_under_auto_is_batched_on_the_vector_engine(tmp_path):
    text = (
        '[experiment]\nname = "auto_small"\nseeds = 3\nhorizon = "4 tp_max"\nengine = "{e}"\n'
        '[primitive]\nname = "size_estimation"\n[params]\ntp_max = 60\nt_ref = 3\n'
        '[topology]\nkind = "random_disc"\nn = 20\nradius = 1.5\n'
        '[sweep]\n"params.tp_max" = [40, 60]\n'
    )
    tables = {}
    for engine in ("simpy", "auto"):
        out = tmp_path / engine
        run_experiment(parse_config(text.format(e=engine)), out)
        tables[engine] = pd.read_parquet(out / "runs.parquet").sort_values("run_id")
    auto, simpy = tables["auto"], tables["simpy"]
    assert set(auto["engine"]) == {"vector"}  # small swarms, but batched
    drop = ["wall_s", "engine", "experiment.engine"]
    pd.testing.assert_frame_equal(
        auto.drop(columns=drop).reset_index(drop=True),
        simpy.drop(columns=[c for c in drop if c in simpy]).reset_index(drop=True),
    )


@pytest.mark.slow
def test_a_config_naming_no_engine_runs_under_auto_and_records_the_engine(tmp_path):
    """The default engine of a config is "auto": a swarm large enough for the vector
    engine runs there, a small one (alone) on the SimPy engine, each row says which; a
    config asking for "simpy" records "simpy" for every run."""
    n = AUTO_MIN_AGENTS["vector form"]
    text = (
        '[experiment]\nname = "default"\nseeds = 1\nhorizon = 300\n{engine}'
        '[primitive]\nname = "size_estimation"\n[params]\ntp_max = 100\n'
        '[topology]\nkind = "ring"\nn = 10\n'
        f'[sweep]\n"topology.n" = [10, {n}]\n'
    )
    engines = {}
    for given in ("", 'engine = "simpy"\n'):
        out = tmp_path / str(len(given))
        run_experiment(parse_config(text.format(engine=given)), out, batch=False)
        runs = pd.read_parquet(out / "runs.parquet").sort_values("topology.n")
        assert "experiment.engine" not in runs.columns  # no engine named or the default
        engines[given] = runs["engine"].tolist()
    assert engines == {"": ["simpy", "vector"], 'engine = "simpy"\n': ["simpy", "simpy"]}
