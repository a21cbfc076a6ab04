"""``engine = "auto"``: the vector engine where it models the inputs and the swarm is
large enough, else the SimPy engine; the runs table records the engine each run used."""

from __future__ import annotations

import networkx as nx
import pandas as pd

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
