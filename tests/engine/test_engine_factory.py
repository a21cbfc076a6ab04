"""The engine factory: one place chooses the engine a simulation runs on."""

from __future__ import annotations

import networkx as nx
import pytest

from wospp_des.engine.engines import ENGINES
from wospp_des.engine.simulation import Simulation, make_simulation
from wospp_des.engine.vector import VectorSimulation
from wospp_des.errors import ConfigError
from wospp_des.primitives import SizeEstimation

from helpers.vector import assert_same_result


def test_the_factory_builds_each_engine_and_the_class_call_is_the_factory():
    g = nx.cycle_graph(6)
    assert "__new__" not in vars(Simulation)
    assert type(make_simulation(g, SizeEstimation)) is Simulation
    assert type(make_simulation(g, SizeEstimation, engine="vector")) is VectorSimulation
    assert type(Simulation(g, SizeEstimation, engine="vector")) is VectorSimulation
    assert set(ENGINES) == {"simpy", "vector", "auto"}
    a = make_simulation(g, SizeEstimation, engine="vector", seed=4).run(300)
    b = Simulation(g, SizeEstimation, engine="vector", seed=4).run(300)
    assert_same_result(a, b)


def test_a_subclass_of_the_simpy_engine_builds_itself():
    class Mine(Simulation):
        pass

    assert type(Mine(nx.path_graph(3), SizeEstimation, engine="vector")) is Mine


def test_an_unknown_engine_is_refused_by_name():
    with pytest.raises(ConfigError, match=r"experiment\.engine.*'numpy'") as err:
        Simulation(nx.path_graph(3), SizeEstimation, engine="numpy")
    assert err.value.key == "experiment.engine"


def test_what_only_the_simpy_engine_models_narrows_by_name():
    from wospp_des.engine.simulation import simpy_simulation

    g = nx.path_graph(3)
    sim = Simulation(g, SizeEstimation)
    assert simpy_simulation(sim, "moving agents") is sim
    with pytest.raises(ConfigError, match=r"moving agents needs engine 'simpy'"):
        simpy_simulation(Simulation(g, SizeEstimation, engine="vector"), "moving agents")
